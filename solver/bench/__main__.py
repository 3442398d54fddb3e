"""``python -m solver.bench {lbm,dem,coupled,stream,compile} [--json] ...``: benchmarks that print figures."""

from __future__ import annotations

import importlib
import sys

BENCHES = ("lbm", "dem", "coupled", "stream", "compile")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in BENCHES:
        print(f"usage: python -m solver.bench {{{','.join(BENCHES)}}} [--json] [options]", file=sys.stderr)
        return 2
    module = importlib.import_module(f"solver.bench.{argv[0]}")
    return int(module.main(argv[1:]) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
