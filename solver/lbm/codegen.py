"""Code generator for the unrolled bulk kernels in ``solver/lbm/_generated/`` (one module per stencil).

Why generated code: with every population a scalar local, the moments (MISSION eqs. 9, 10), the
equilibrium (eq. 6), the TRT/BGK collision with Guo forcing (eqs. 5, 7) and the PSM blend (eq. 12)
become straight-line code, and the loop along z (contiguous) has only fixed-offset loads and
stores, which LLVM vectorises (``tests/lbm/test_generated.py`` checks the vector types and that a
float32 kernel has no ``fpext``). The populations are passed as Q separate arrays (the slices
``f[a]`` of the state) to functions compiled with ``noalias`` (``solver.lbm._numba_noalias``), so
LLVM needs no runtime alias checks between the 2Q streams.

The generated modules are committed (Numba's on-disk cache needs a real source file); regenerate with
``python -m solver.lbm.codegen`` and a test checks the committed files equal a fresh generation.

Functions in each module (x, y: the row; z in [1, nz - 1): the row's bulk; in-place AA pattern, see
``kernels.py``):

* ``row_aa(g_0..g_{Q-1}, x, y0, y1, z0, z1, zmo, zpo, s, prm)``: both AA parities in one kernel. The
  even step (s = 0) reads slot a of the cell and writes f*_a into slot abar of the same cell. The odd
  step (s = 1) reads slot abar of cell x - c_a and writes f*_a into slot a of x + c_a (x, y wrapped
  periodically; the z neighbours at z + zmo and z + zpo: -s and +s in the bulk, 1 <= z < nz - 1, and
  the wrapped offsets at the periodic z ends, so a periodic z needs no general path). Written for the
  mirrored populations f'_b = f_bbar, the odd step is the even one with offsets: f'_b from slot b of
  x + s c_b, f'*_b to slot bbar of x - s c_b. The lattice is symmetric under c -> -c, so the
  collision of the mirrored populations is the mirror of the collision when the odd vectors -- body
  force, solid velocity, exchanged momentum -- are negated, and exactly so in floating point
  (negation is exact, the same operations run on the same magnitudes): ``prm`` then carries -F (the
  driver's ``prm_odd``, with the sign ``usg`` = -1 that negates u_s as read and the exchange as
  written). One kernel for both parities halves the unrolled code Numba compiles.
* ``plane_mix`` (segments of a plane's rows, both parities as ``row_aa``): the same with the PSM blend of
  psm.py on plane buffers (weight B, solid velocity, exchanged momentum per cell) that the driver
  fills from the plane's slots in slot order (psm.PSMField) and empties back after the collision;
  ``ntf`` = 1 adds the Noble-Torczynski bounce-back of the non-equilibrium part, 0 is the paper's.
  Its plain segments (no solid cell) take the forced closed-form body if the lattice is forced
  (``frc``), else ``row_aa``'s unforced body.
* ``aa_step(x0, x1, f, g.., ...)``: the driver, one AA step of the planes x0 <= x < x1, serial and
  without the GIL; ``fluid.run_slabs`` runs its slabs on threads.

``prm`` (population dtype, layout ``prm_layout(vs)``) carries every constant, so float32 kernels
contain no float64 literal.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from solver.lbm.velocity_sets import D3Q15, D3Q19, VelocitySet

OUT_DIR = Path(__file__).with_name("_generated")
COMMON = ["omega_p", "omega_m", "cp", "cm", "one", "half", "three", "k4_5", "k1_5", "hFx", "hFy", "hFz",
          "Fx_", "Fy_", "Fz_", "gp2", "gm", "usg"]


def weight_classes(vs: VelocitySet) -> list[float]:
    return sorted({float(w) for w in vs.w}, reverse=True)


def prm_layout(vs: VelocitySet) -> list[str]:
    """Names of the prm entries: common constants (the TRT rates omega+-, cp, cm = (1 - omega+-)/2,
    the force F and F/2, Guo's factors 2 g+ = 2 - omega+ and g- = 1 - omega-/2 (Guo, Zheng & Shi
    2002), the odd step's sign usg), then the weight w_k of each weight class."""
    return list(COMMON) + [f"w{k}" for k in range(len(weight_classes(vs)))]


def make_prm(vs: VelocitySet, omega_p: float, omega_m: float, body_force, dtype, mirror: bool = False
             ) -> np.ndarray:
    """The bulk kernels' constants (:func:`prm_layout`); ``mirror`` for the odd AA step, which also
    takes -F (module docstring): the solid velocity read and the exchange written change sign."""
    F = np.asarray(body_force, dtype=np.float64)
    vals = dict(omega_p=omega_p, omega_m=omega_m, cp=0.5 * (1.0 - omega_p), cm=0.5 * (1.0 - omega_m), one=1.0,
                half=0.5, three=3.0, k4_5=4.5, k1_5=1.5, hFx=0.5 * F[0], hFy=0.5 * F[1], hFz=0.5 * F[2],
                Fx_=F[0], Fy_=F[1], Fz_=F[2], gp2=2.0 - omega_p, gm=1.0 - omega_m / 2.0,
                usg=-1.0 if mirror else 1.0)
    for k, wk in enumerate(weight_classes(vs)):
        vals[f"w{k}"] = wk
    return np.array([vals[n] for n in prm_layout(vs)], dtype=dtype)


def _lin(coeffs: dict[str, int]) -> str:
    """'a + b - c' from {name: +-1}; '0' terms are dropped."""
    s = ""
    for name, k in coeffs.items():
        if k == 0:
            continue
        s += (" + " if k > 0 else " - ") + name if s else ("" if k > 0 else "-") + name
    return s


def _dot(c, names) -> str:
    return _lin({n: int(ci) for n, ci in zip(names, c, strict=True)})


def _pair_sum(terms: list[str]) -> str:
    """Balanced sum (shorter dependency chains)."""
    while len(terms) > 1:
        terms = [f"({terms[i]} + {terms[i + 1]})" if i + 1 < len(terms) else terms[i]
                 for i in range(0, len(terms), 2)]
    return terms[0]


def _moments(vs: VelocitySet, forced: bool) -> list[str]:
    """Pair sums s_p = f_p + f_pbar and differences d_p, density, momentum j (MISSION eqs. 9, 10) and
    the velocity u = (j + F/2) / rho (Guo)."""
    pairs = list(range(1, vs.Q, 2))
    L = []
    for p in pairs:
        L += [f"s{p} = f{p} + f{p + 1}", f"d{p} = f{p} - f{p + 1}"]
    L.append("rho = " + _pair_sum(["f0"] + [f"s{p}" for p in pairs]))
    for ax, name in enumerate("xyz"):
        L.append(f"j{name} = " + (_lin({f"d{p}": int(vs.c[p, ax]) for p in pairs}) or "zero"))
    L.append("inv = one / rho")
    if forced:
        L += ["ux = (jx + hFx) * inv", "uy = (jy + hFy) * inv", "uz = (jz + hFz) * inv"]
    else:
        L += ["ux = jx * inv", "uy = jy * inv", "uz = jz * inv"]
    return L


def _body(vs: VelocitySet, ind: str, *, stores: list[str]) -> list[str]:
    """Straight-line unforced collision of one fluid cell (row_aa): locals f0..f{Q-1} in,
    p0..p{Q-1} out.

    ``stores[a]`` (e.g. ``"g2[x, y, zc] = p1"``) is emitted as soon as p_a is final, pair by pair: the
    pair's populations then die at once instead of all Q staying live to the end of the body (fewer
    spills; all loads come first, so the in-place AA order is kept)."""
    Q = vs.Q
    wcls = weight_classes(vs)
    kof = {a: wcls.index(float(vs.w[a])) for a in range(Q)}
    L = _moments(vs, False)
    L.append("usq = k1_5 * (ux * ux + uy * uy + uz * uz)")
    for k in range(len(wcls)):
        L += [f"rw{k} = w{k} * rho", f"bs{k} = rw{k} - rw{k} * usq", f"r45_{k} = k4_5 * rw{k}",
              f"r3_{k} = three * rw{k}"]
    L.append(f"p0 = f0 - omega_p * (f0 - bs{kof[0]})")
    L.append(stores[0])
    for p in range(1, Q, 2):
        k = kof[p]
        L.append(f"eu{p} = " + _dot(vs.c[p], ["ux", "uy", "uz"]))
        # the pair's post-collision symmetric / antisymmetric parts P = s/2 - omega+ (s/2 - eq+),
        # M = d/2 - omega- (d/2 - eq-) (eqs. 5, 7 in TRT form): p_i = P + M, p_j = P - M, with
        # cp = (1 - omega+)/2, cm likewise; f_i, f_j are dead once s, d are formed (fewer live values)
        L.append(f"P{p} = cp * s{p} + omega_p * (bs{k} + r45_{k} * eu{p} * eu{p})")
        L.append(f"M{p} = cm * d{p} + omega_m * (r3_{k} * eu{p})")
        L.append(f"p{p} = P{p} + M{p}")
        L.append(f"p{p + 1} = P{p} - M{p}")
        L += [stores[p], stores[p + 1]]
    return [ind + s for s in L]


_AX = "xyz"


def _quad(c) -> str:
    """c^T Pi c for a lattice vector c (entries 0, +-1) from the locals Pxx.. (diagonal), Pxy2.. (twice
    the off-diagonal), Sxy.. (= Pxx + Pyy) and trP (the trace)."""
    nz = [a for a in range(3) if c[a]]
    if len(nz) == 1:
        return f"P{_AX[nz[0]]}{_AX[nz[0]]}"
    if len(nz) == 2:
        a, b = nz
        sg = "+" if c[a] * c[b] > 0 else "-"
        return f"S{_AX[a]}{_AX[b]} {sg} P{_AX[a]}{_AX[b]}2"
    terms = "".join(f" {'+' if c[a] * c[b] > 0 else '-'} P{_AX[a]}{_AX[b]}2"
                    for a, b in ((0, 1), (0, 2), (1, 2)))
    return "trP" + terms


def _closed_body(vs: VelocitySet, ind: str, solid: bool, bi: str = "zb", *, stores: list[str]) -> list[str]:
    """The plane kernel's forced cell in closed form; ``solid``: the PSM cell (MISSION eq. 12, psm.py),
    else the plain forced collision (B = 0 below: no B, u_s or exchange). The forced TRT collision and
    the blend with the solid state are folded into one equilibrium-like update per pair. With B the
    weight, n = ntf (1: Noble-Torczynski, 0: the paper's), v = u_s (as read, mirrored on the odd step)
    and the pair's symmetric / antisymmetric parts (p_i = P' + M', p_j = P' - M'):

        P' = (1 - B) P + B [f^eq,+(v) + n (s/2 - f^eq,+(u))]
           = cS s + w rho [K + 4.5 c.Pi.c],   cS = (1 - B)(1 - omega+)/2 + n B/2
        M' = (1 - B) M + B [f^eq,-(v) - n (d/2 - f^eq,-(u))]
           = cD d + 3 w rho c.V,              cD = (1 - B)(1 - omega-)/2 - n B/2

    where, with A = (1 - B) omega+ - n B and Guo's source folded in,
    Pi = A u u + B v v + (1 - B)(2 - omega+)/rho sym(F u) (a symmetric tensor), K = A + B - 1.5 tr Pi,
    V = ((1 - B) omega- + n B) u + B v + (1 - B)(1 - omega-/2)/rho F. Pi, K and V are formed once per
    cell, so a pair costs about what it costs in the plain body (c.Pi.c is one add: Pxx + Pyy +- 2 Pxy),
    instead of two equilibria, the collision and the blend (~2.5x the arithmetic).
    The exchange B sum_a c_a (f*_a - f^sol_a) is then B [(j + F) - (rho v + n (rho u - j))]
    = B [j + (1 - n/2) F - rho v] (the momentum of the forced collision is j + F), three FMAs a cell."""
    Q = vs.Q
    wcls = weight_classes(vs)
    kof = {a: wcls.index(float(vs.w[a])) for a in range(Q)}
    L = _moments(vs, True)
    if solid:
        # B = 0 at the fluid cells of a PSM segment: the driver zeroes each plane's B after it
        L += [f"b = bw[{bi}]", f"vx = usg * sx[{bi}]", f"vy = usg * sy[{bi}]", f"vz = usg * sz[{bi}]",
              "ob = one - b", "bn = b * ntf",
              "A = ob * omega_p - bn", "cS = ob * cp + half * bn", "cD = ob * cm - half * bn",
              "am = ob * omega_m + bn", "gF = ob * gp2 * inv", "gV = ob * gm * inv"]
        bv = {a: f" + bv{a} * v{a}" for a in _AX}
        bv2 = {a + b_: f" + (bv{a} + bv{a}) * v{b_}" for a, b_ in ("xy", "xz", "yz")}
    else:  # B = 0: A = omega+, cS = cp, cD = cm
        L += ["A = omega_p", "cS = cp", "cD = cm", "am = omega_m", "gF = gp2 * inv", "gV = gm * inv"]
        bv = dict.fromkeys(_AX, "")
        bv2 = dict.fromkeys(("xy", "xz", "yz"), "")
    for a in _AX:
        L.append(f"W{a} = A * u{a} + gF * F{a}_")
        if solid:
            L.append(f"bv{a} = b * v{a}")
    for a in _AX:
        L.append(f"P{a}{a} = W{a} * u{a}{bv[a]}")
    for a, b_ in ("xy", "xz", "yz"):
        L.append(f"P{a}{b_}2 = u{a} * W{b_} + u{b_} * W{a}{bv2[a + b_]}")
    L.append("trP = Pxx + Pyy + Pzz")
    if any(np.count_nonzero(vs.c[p]) == 2 for p in range(1, Q, 2)):
        L += ["Sxy = Pxx + Pyy", "Sxz = Pxx + Pzz", "Syz = Pyy + Pzz"]
    L.append("K = (A + b) - k1_5 * trP" if solid else "K = A - k1_5 * trP")
    for a in _AX:
        L.append(f"V{a} = am * u{a}" + (f" + bv{a}" if solid else "") + f" + gV * F{a}_")
    for k in range(len(wcls)):
        L += [f"rw{k} = w{k} * rho", f"rK{k} = rw{k} * K"]
        if k != kof[0]:  # the moving populations' classes
            L += [f"r45_{k} = k4_5 * rw{k}", f"r3_{k} = three * rw{k}"]
    L.append(f"p0 = (cS + cS) * f0 + rK{kof[0]}")
    L.append(stores[0])
    for p in range(1, Q, 2):
        k = kof[p]
        L.append(f"P{p} = cS * s{p} + (rK{k} + r45_{k} * ({_quad(vs.c[p])}))")
        L.append(f"M{p} = cD * d{p} + r3_{k} * ({_dot(vs.c[p], ['Vx', 'Vy', 'Vz'])})")
        L.append(f"p{p} = P{p} + M{p}")
        L.append(f"p{p + 1} = P{p} - M{p}")
        L += [stores[p], stores[p + 1]]
    if solid:
        L.append("ub = usg * b")  # the exchange as written: mirrored back on the odd step
        for a in _AX:  # over the cell's u_s (read above): one plane buffer per component, not two
            L.append(f"s{a}[{bi}] = ub * (j{a} + eF{a} - rho * v{a})")
    return [ind + s for s in L]


def _header(vs, psm):
    g = ", ".join(f"g{a}" for a in range(vs.Q))
    extra = ", bw, sx, sy, sz, ntf" if psm else ""
    return g, extra


def _consts(vs, ind) -> list[str]:
    L = [f"{n} = prm[{i}]" for i, n in enumerate(prm_layout(vs))]
    L.append("zero = one - one")
    return [ind + s for s in L]


def _aa_at(vs: VelocitySet):
    """``at(b)``: slot b of cell ``x + s c_b`` with the neighbour indices named xm/x/xp, ym/y/yp,
    zm/zc/zp (``x - s``, ``x``, ``x + s``; ``s`` = 0 on the even AA step, 1 on the odd one)."""
    X = {-1: "xm", 0: "x", 1: "xp"}
    Y = {-1: "ym", 0: "y", 1: "yp"}
    Z = {-1: "zm", 0: "zc", 1: "zp"}

    def at(b):
        cx, cy, cz = (int(v) for v in vs.c[b])
        return f"g{b}[{X[cx]}, {Y[cy]}, {Z[cz]}]"
    return at


def _index_setup(ind: str = "    ") -> list[str]:
    return [f"{ind}nx = g0.shape[0]", f"{ind}ny = g0.shape[1]",
            f"{ind}xm = x - s if x - s >= 0 else nx - 1", f"{ind}xp = x + s if x + s < nx else 0"]


def _row_indices(ind: str) -> list[str]:
    return [f"{ind}ym = y - s if y - s >= 0 else ny - 1", f"{ind}yp = y + s if y + s < ny else 0"]


def _z_indices(ind: str) -> list[str]:
    """z of the cell and of its neighbours ``z - s`` (zm) and ``z + s`` (zp) as offsets ``zmo`` / ``zpo``
    held constant over a z loop: -s / +s in the bulk; at a periodic z end of the odd step the offset
    that wraps (z = 0: zmo = nz - 1; z = nz - 1: zpo = 1 - nz), so the bulk kernels also run the
    periodic wrap of the z ends and the general path is left to non-periodic z faces."""
    return [f"{ind}zc = np.uintp(z)  # unsigned: no negative-index wrap, the loop vectorises",
            f"{ind}zm = np.uintp(z + zmo)", f"{ind}zp = np.uintp(z + zpo)"]


def _row(vs: VelocitySet) -> list[str]:
    g, _ = _header(vs, False)
    L = ["@njit(**ROW_OPTIONS)", f"def row_aa({g}, x, y0, y1, z0, z1, zmo, zpo, s, prm):",
         '    """AA step on the cells y0 <= y < y1, z0 <= z < z1 of plane x (module docstring): f_b from',
         '    slot b of x + s c_b, f*_b to slot bbar of x - s c_b, the z neighbours at z + zmo and z + zpo',
         '    (-s and +s in the bulk; wrapped at a periodic z end, _z_indices); s = 1 (odd) needs the',
         '    mirrored constants (codegen.make_prm with -F)."""']
    L += _consts(vs, "    ")
    L += _index_setup()
    at = _aa_at(vs)
    ind = "            "
    L.append("    for y in range(y0, y1):")
    L += _row_indices("        ")
    L.append("        for z in range(z0, z1):")
    L += _z_indices(ind)
    L += [f"{ind}f{b} = {at(b)}" for b in range(vs.Q)]
    L += _body(vs, ind, stores=[f"{at(vs.opp[b])} = p{b}" for b in range(vs.Q)])
    return L


def _plane_mix(vs: VelocitySet) -> list[str]:
    """The bulk rows y0 <= y < y1 of plane x, each cut into segments (CSR ``seg_ptr`` per row):
    ``seg_psm[s]`` picks the PSM body or a plain one (forced if ``frc``) for cells
    ``seg_lo[s] <= z < seg_hi[s]`` of its row, with the z neighbours at the segment's offsets
    ``seg_zmo[s]``, ``seg_zpo[s]`` (_z_indices); both AA parities (``s`` as in ``row_aa``). One call
    per plane: a call passes 2Q array structs and reloads the constants (~150 ns), which neither short
    runs of solid cells nor rows of ~50 cells can afford one call each. The PSM buffers are flat per
    plane, cell (y, z) at ``y nz + z``."""
    g, extra = _header(vs, True)
    L = ["@njit(**ROW_OPTIONS)",
         f"def plane_mix({g}, x, y0, y1, seg_ptr, seg_lo, seg_hi, seg_psm, seg_zmo, seg_zpo, s, frc, "
         f"prm{extra}):",
         '    """AA step of the bulk rows of plane x by segments (codegen._plane_mix)."""']
    L += _consts(vs, "    ")
    # the force in the PSM exchange (_closed_body): (1 - n/2) F
    L += ["    eFk = one - half * ntf", "    eFx = eFk * Fx_", "    eFy = eFk * Fy_", "    eFz = eFk * Fz_"]
    L += _index_setup()
    L.append("    nz = g0.shape[2]")
    at = _aa_at(vs)
    loads = [f"f{b} = {at(b)}" for b in range(vs.Q)]
    stores = [f"{at(vs.opp[b])} = p{b}" for b in range(vs.Q)]
    L.append("    for y in range(y0, y1):")
    L += _row_indices("        ")
    L.append("        yoff = y * nz")
    taken = set(re.findall(r"[A-Za-z_]\w*", "\n".join(L)))  # the arguments, constants, row indices
    # three bodies: PSM, plain forced (closed form with B = 0) and plain unforced (row_aa's): on an
    # unforced lattice the plain segments of a PSM plane cost what row_aa's cells cost (the forced
    # closed form took 8 % more of the PSM bench's slab step, 120^3, 1 thread, measured). Each body
    # in a loop of its own over the row's segments (the AA step may update cells in any order: each
    # reads exactly the slots it writes), not as branches of one loop: with the branches the plain
    # segments ran ~25 % slower than row_aa's cells, the same arithmetic (one plane of 200^2 cells,
    # D3Q15 float32, 76 against 54 us; as three loops 59 us, measured). Still one pass over the
    # plane, row by row (two passes, one per body, were slower at 2 threads: the plane's
    # populations streamed twice).
    for cond, kind in (("seg_psm[sg]", "psm"), ("frc and not seg_psm[sg]", "forced"),
                       ("not frc and not seg_psm[sg]", "plain")):
        B = ["        for sg in range(seg_ptr[y], seg_ptr[y + 1]):",  # renamed per loop (_single_assignment)
             f"            if {cond}:",
             "                zmo = seg_zmo[sg]",
             "                zpo = seg_zpo[sg]",
             "                for z in range(seg_lo[sg], seg_hi[sg]):"]
        ind = "                    "
        B += _z_indices(ind)
        if kind == "psm":
            B.append(f"{ind}zb = np.uintp(yoff + z)")
        B += [ind + x for x in loads]
        if kind == "plain":
            B += _body(vs, ind, stores=stores)
        else:
            B += _closed_body(vs, ind, kind == "psm", stores=stores)
        L += _single_assignment(B, taken)
    return L


_ASSIGN = re.compile(r"^(\s*)([A-Za-z_]\w*) = (.*)$")
_FOR = re.compile(r"^(\s*)for ([A-Za-z_]\w*) in (.*)$")


def _single_assignment(lines: list[str], taken: set[str]) -> list[str]:
    """Rename the local names of straight-line generated code so that each is assigned once in the
    function: a name assigned again (``P1 = P1 + b * S1``), or already assigned in another branch
    (``taken``, updated), gets a fresh name from there on. The code computes the same; Numba's SSA
    reconstruction then has nothing to do for these names (it took 1.0 s of plane_mix's cold
    compile per stencil x precision with the two bodies sharing ~150 names, measured)."""
    current: dict[str, str] = {}
    word = re.compile(r"(?<![\w.])([A-Za-z_]\w*)\b")

    def rename(text: str) -> str:
        return word.sub(lambda m: current.get(m.group(1), m.group(1)), text)

    def define(name: str) -> str:
        new, k = name, 0
        while new in taken:
            k += 1
            new = f"{name}_{k}"
        taken.add(new)
        current[name] = new
        return new

    out = []
    for line in lines:
        m = _ASSIGN.match(line) or _FOR.match(line)
        if m is None:
            out.append(rename(line))
            continue
        ind, name, rhs = m.groups()
        rhs = rename(rhs)  # the right-hand side reads the names as they were before this line
        lhs = define(name)
        out.append(f"{ind}{lhs} = {rhs}" if m.re is _ASSIGN else f"{ind}for {lhs} in {rhs}")
    return out


# the general path's arguments after the buffers: the PSM blend's, the face rules'
_PSM_ARGS = "bw, sx, sy, sz, sx, sy, sz, nt, c, w, opp, kprm"  # the exchange over u_s, as plane_mix
_FACE_ARGS = "ci, c, w, opp, face_kind, face_val, kprm"


def _general_row(ind: str) -> list[str]:
    """The general path (kernels.py) on row (x, y), any faces, row buffers of the row's width:
    gather, moments, collision, PSM blend, face rules, scatter. Called from the generated driver, not
    through a kernels.py function of its own: such a function's LLVM module links every helper and is
    optimised and code-generated once more, only to be linked into ``aa_step`` again (measured)."""
    return [f"{ind}_gather_row(f, x, y, parity, ci, opp, face_kind, buf)",
            f"{ind}_moments_row(buf, c, kprm, rho, ux, uy, uz)",
            f"{ind}_collide_row(buf, out, c, w, kprm, rho, ux, uy, uz, usq, uF)",
            f"{ind}if has_solid:",
            f"{ind}    for j in range(nz):",
            f"{ind}        ys_row[j] = y",
            f"{ind}    _psm_row(buf, out, solid_index, x, ys_row, zs_row, {_PSM_ARGS},",
            f"{ind}             rho, ux, uy, uz, usq)",
            f"{ind}_reflect(buf, out, x, y, (nx, ny, nz), {_FACE_ARGS}, rho, ux, uy, uz, usq)",
            f"{ind}_scatter_row(f, x, y, parity, ci, opp, face_kind, out)"]


def _general_line(ind: str) -> list[str]:
    """The general path on the cells (x, ysb[j], ze): the end ze = 0 or nz - 1 of the plane's bulk rows
    at a non-periodic z face, in one line (link kinds looked up once per population and y class,
    loops along the line), buffers of exactly the line's length (the helpers loop over all
    of a buffer's columns). See _general_row for why the calls are generated here."""
    return [f"{ind}for j in range(nl):",
            f"{ind}    zsl[j] = ze",
            f"{ind}_gather_line(f, x, ysb, ze, parity, ci, opp, face_kind, bufl)",
            f"{ind}_moments_row(bufl, c, kprm, rhol, uxl, uyl, uzl)",
            f"{ind}_collide_row(bufl, outl, c, w, kprm, rhol, uxl, uyl, uzl, usql, uFl)",
            f"{ind}if has_solid:",
            f"{ind}    _psm_row(bufl, outl, solid_index, x, ysb, zsl, {_PSM_ARGS},",
            f"{ind}             rhol, uxl, uyl, uzl, usql)",
            f"{ind}_reflect_line(bufl, outl, x, ysb, ze, (nx, ny, nz), {_FACE_ARGS},",
            f"{ind}              rhol, uxl, uyl, uzl, usql)",
            f"{ind}_scatter_line(f, x, ysb, ze, parity, ci, opp, face_kind, outl)"]


def _body_velocity(ind: str) -> list[str]:
    """u_s of the plane's slots from the rigid motion of its entries' particles, into the plane buffers
    (zero at the plane's start): kernels.body_velocity_plane, one call per plane."""
    return [f"{ind}body_velocity_plane(sx, sy, sz, eptr[x], eptr[x + 1], ent_p, ent_ii, ent_r, rmeta, rw, "
            "bx, bv, bom)"]


def _body_loads(ind: str) -> list[str]:
    """Each entry's force and torque from its pairs' exchange in the plane buffers, into part6[e]:
    kernels.body_loads_plane, one call per plane."""
    return [f"{ind}body_loads_plane(sx, sy, sz, eptr[x], eptr[x + 1], ent_p, ent_ii, ent_r, rmeta, rw, bx, "
            "part6, acc)"]


def _driver(vs: VelocitySet) -> list[str]:
    g = ", ".join(f"g{a}" for a in range(vs.Q))
    psm = "bw, sx, sy, sz, ntf"

    def pick(ind, z0, z1, zmo, zpo, y0="ylo", y1="y + 1"):
        return [f"{ind}row_aa({g}, x, {y0}, {y1}, {z0}, {z1}, {zmo}, {zpo}, sp, kp)"]

    def add_seg(ind, lo, hi, psm, zmo, zpo):
        return [f"{ind}seg_lo[nseg] = {lo}", f"{ind}seg_hi[nseg] = {hi}", f"{ind}seg_psm[nseg] = {psm}",
                f"{ind}seg_zmo[nseg] = {zmo}", f"{ind}seg_zpo[nseg] = {zpo}", f"{ind}nseg += 1"]

    def wrap_cell(ind, ze, zmo, zpo):
        # a periodic z end of the odd step: a one-cell segment of its own (its offsets wrap), PSM if
        # the cell holds solid
        return [f"{ind}a = np.uint64(yoff + {ze})",
                f"{ind}psm = ((bits[a >> u6] >> (a & u63)) & u1) != u0",
                *add_seg(ind, ze, f"{ze} + 1", "psm", zmo, zpo)]

    return [
        "@njit(**ENTRY_OPTIONS)",
        f"def aa_step(x0, x1, f, {g}, parity, prm, prm_odd, forced, ci, c, w, opp, kprm, face_kind,",
        "            face_val, swapped, has_solid, solid_index, plane_offs, slot_cell, pb, pbits, us_slot,",
        "            ex_slot, nt, ntf, bodies, bx, bv, bom, eptr, ent_p, ent_ii, ent_r, rmeta, rw, part6):",
        '    """One in-place AA step (parity 0 even, 1 odd) of the planes x0 <= x < x1 of the lattice.',
        "    Serial and without the GIL: fluid.run_slabs runs contiguous slabs of planes on threads (each",
        "    plane reads exactly the memory it writes, so any split is race-free and gives the same bits).",
        "    Not a Numba prange: the parallel-loop passes and the callees compiled again for the parallel",
        "    gufunc cost ~9 s more cold compile per stencil x precision (measured), for no run-time gain.",
        "    Bulk rows (kernels.bulk_row): the generated row kernels (blocks of rows) without solid, the",
        "    plane kernel by segments (plain / PSM) with solid; the periodic wrap of the odd step's z ends",
        "    by the same kernels with wrapped z offsets (_z_indices); the z ends of the bulk rows at",
        "    non-periodic z faces (two lines per plane) and rows on non-periodic x/y faces take the general",
        "    path (kernels.py). With solid (psm.PSMField: slots ordered by x-plane, plane x's in",
        "    plane_offs[x] .. plane_offs[x + 1], slot g at flat cell slot_cell[g]) plane x reads B and its",
        "    solid cells' bits from the field's plane arrays pb[x] and pbits[x] (filled once per slot list,",
        "    zero but at the plane's slots: psm.PSMField.attach_slots); each plane copies its slots' u_s",
        "    into a plane buffer that stays in cache, in slot order, and after the collision their",
        "    exchange (written over u_s) back: a fluid cell of a PSM segment reads B = 0 (its u_s entry",
        "    is stale but finite, and the blend with B = 0 is the identity).",
        "    With ``bodies`` (psm.PSMField.attach_bodies: the slots are cells of rigid spheres, given as",
        "    the mapper's (particle, cell) pairs) u_s is not read from the slots but formed in the plane",
        "    buffers from the particles' rigid motion, u_s,c = sum_p w_pc (v_p + omega_p x (x_c - x_p)),",
        "    and the exchange is not written back: each (particle, plane) entry sums its pairs' force and",
        "    torque into part6 instead (solid_fraction._update_velocity and forces._loads, fused into the",
        "    plane loop: their two passes over the slot arrays are gone, the plane buffers stay in cache).",
        "    The pairs come as runs (psm.body_runs: up to LANES consecutive cells of a row, padded with",
        "    share 0 to LANES), so both passes are fixed-width vector loops (kernels.body_velocity_plane,",
        "    body_loads_plane, one call per plane).",
        '    """',
        "    Q, nx, ny, nz = f.shape",
        "    dt = f.dtype",
        "    # the bulk kernels' parity: s = 0 even, 1 odd; the odd step runs mirrored (module docstring):",
        "    # force and solid velocity negated, and so the exchange it gives back (prm_odd's usg)",
        "    sp = np.int64(parity)",
        "    kp = prm if parity == 0 else prm_odd",
        "    # the faces whose links need the general path on this step: on the even step no cell reads or",
        "    # writes a neighbour, and a resting wall's rule leaves the populations as they are (its",
        "    # bounce-back happens on the odd step: kernels.py), so its rows run the bulk kernels then; a",
        "    # moving wall (its rule subtracts 6 w rho c.u_w on both steps) and a pressure face do not;",
        "    # on the odd step the faces ``swapped`` (wall_swaps.py: the caller swapped their",
        "    # resting-wall slot pairs, so the periodic kernels bounce back there) run them too",
        "    gk = face_kind.copy()",
        "    for fc in range(6):",
        "        if parity == 0:",
        "            if (face_kind[fc] == 1 and face_val[fc, 0] == 0.0 and face_val[fc, 1] == 0.0",
        "                    and face_val[fc, 2] == 0.0):",
        "                gk[fc] = 0",
        "        elif swapped[fc]:",
        "            gk[fc] = 0",
        "    zper = gk[4] == 0 and gk[5] == 0",
        "    # z offsets of the bulk (-s, +s) and of the odd step's periodic wraps at z = 0 and z = nz - 1",
        "    zmo_b, zpo_b = -sp, sp",
        "    w0m, w0p, w1m, w1p = np.int64(nz - 1), np.int64(1), np.int64(-1), np.int64(1 - nz)",
        # the work buffers of a plane, allocated once per call and reused by each plane (every plane
        # writes what it reads of them)
        "    zs_row = np.arange(nz)",
        "    ys_row = np.empty(nz, np.int64)  # a general row's y, per buffer column (the PSM blend)",
        "    z0w, z1w = np.int64(0), np.int64(nz - 1)",
        "    # the general path's buffers: float64 for both population dtypes (kernels.py docstring)",
        "    f8 = np.float64",
        "    buf = np.empty((Q, nz), f8)",
        "    out = np.empty((Q, nz), f8)",
        "    rho, ux, uy, uz, usq, uF = (np.empty(nz, f8), np.empty(nz, f8), np.empty(nz, f8),",
        "                               np.empty(nz, f8), np.empty(nz, f8), np.empty(nz, f8))",
        "    ys_bulk = np.empty(ny, np.int64)  # a plane's bulk rows, for their z ends",
        "    # the plane buffers of the solid: cell (y, z) at y nz + z (only cells of PSM segments are",
        "    # read). B is the field's plane array pb[x] (bw below; these zeros only without solid), zero",
        "    # at every cell but the plane's slots, so a fluid cell of a PSM segment blends with B = 0; its",
        "    # u_s is finite there. A cell's exchange is written over its u_s (read before it in the same",
        "    # cell): three buffers, not six (in cache more often: at 200^2 cells a plane, 480 KB against",
        "    # 960 KB). With rigid bodies the three are zero at every plane's start (the plane after it",
        "    # clears them whole when a quarter or more of its cells are slots: 6 % off the bed's LBM step,",
        "    # measured), and u_s is summed into them. LANES cells past the plane: the rigid bodies' runs",
        "    # are LANES wide (padded lanes of a run at the plane's last cells read and add zero there)",
        "    npl = ny * nz if has_solid else 1",
        "    nb = npl + LANES",
        "    sx, sy, sz = np.zeros(nb, dt), np.zeros(nb, dt), np.zeros(nb, dt)",
        "    bw = np.zeros(1, dt)  # B: pb[x] on a plane with solid; no PSM segment reads it without",
        "    acc = np.empty((6, LANES))  # the bodies' load pass: per-lane sums",
        "    # which cells of the plane hold a slot, one bit each (cell y nz + z at bit (y nz + z) % 64 of",
        "    # word (y nz + z) // 64; the field's pbits[x], set once per slot list): the segments are cut",
        "    # from it at a cost per chunk, not per cell, and solid_index is not streamed from memory.",
        "    # pb and pbits are kept between steps: until session 27 each plane copied its slots' B into a",
        "    # plane buffer and set their bits, and cleared both after it (the packed bed's LBM step",
        "    # 5-10 % slower, the same bits; benchmarks/coupled.md)",
        "    bits = np.zeros(1, np.uint64)  # pbits[x] on a plane with solid, unread without",
        "    u0, u1, u6, u56, u63, u64 = (np.uint64(0), np.uint64(1), np.uint64(6), np.uint64(56),",
        "                                 np.uint64(63), np.uint64(64))",
        "    full = np.uint64(2**CHUNK - 1)",
        "    # segments per row <= chunks per row <= nz // CHUNK + 1",
        "    mseg = ny * (nz // CHUNK + 4) if has_solid or forced else 1  # + the two wrap cells",
        "    seg_lo, seg_hi = np.empty(mseg, np.int64), np.empty(mseg, np.int64)",
        "    seg_zmo, seg_zpo = np.empty(mseg, np.int64), np.empty(mseg, np.int64)",
        "    seg_psm = np.empty(mseg, np.bool_)",
        "    seg_ptr = np.zeros(ny + 1, np.int64)",
        "    # the z-end lines' buffers (at non-periodic z faces), sliced to each plane's bulk rows",
        "    zsl_all = np.empty(ny, np.int64)",
        "    bufl_all, outl_all = np.empty(Q * ny, f8), np.empty(Q * ny, f8)",
        "    line_all = np.empty(6 * ny, f8)",
        "    for xu in range(x0, x1):",
        "        # one integer type for every kernel argument: a literal -1 or another integer type would",
        "        # compile each row kernel again for that signature",
        "        x = np.int64(xu)",
        "        base = x * npl",
        "        if has_solid:  # the plane's B and solid bits, kept by the field (pb, pbits)",
        "            bw = pb[x]",
        "            bits = pbits[x]",
        "        if has_solid and not bodies:  # the plane's slots' u_s into the buffers (population dtype)",
        "            for gs in range(plane_offs[x], plane_offs[x + 1]):",
        "                cl = np.uintp(slot_cell[gs] - base)  # unsigned: no negative-index wrap",
        "                sx[cl] = us_slot[gs, 0]",
        "                sy[cl] = us_slot[gs, 1]",
        "                sz[cl] = us_slot[gs, 2]",
        "        elif has_solid:  # u_s from the rigid motion of the plane's entries",
        "            # (summed into buffers that are zero: each plane clears them after it)",
        *_body_velocity("            "),
        "        nbulk = 0",
        "        ylo = np.int64(-1)  # first row of the current block of fluid rows (one call per block)",
        "        nseg = 0",
        "        seg_ptr[0] = 0",
        "        for y in range(ny):",
        "            if not bulk_row(x, y, nx, ny, nz, gk):",
        *_general_row("                "),
        "                seg_ptr[y + 1] = nseg",
        "                continue",
        "            zlo, zhi = np.int64(1), np.int64(nz - 1)",
        "            wrap = False  # the odd step's periodic z ends: bulk kernels, wrapped offsets",
        "            if zper:",
        "                if parity == 0:",
        "                    zlo, zhi = np.int64(0), np.int64(nz)  # the even step touches no neighbour",
        "                else:",
        "                    wrap = True",
        "            else:  # its z ends at the z faces: the plane's z-end lines (_general_line)",
        "                ys_bulk[nbulk] = y",
        "                nbulk += 1",
        "            if not has_solid and not forced:  # blocks of rows by the unforced row kernels",
        "                if ylo < 0:",
        "                    ylo = y",
        "                if y == ny - 1 or not bulk_row(x, y + 1, nx, ny, nz, gk):",
        *pick("                    ", "zlo", "zhi", "zmo_b", "zpo_b"),
        "                    if wrap:",
        *pick("                        ", "z0w", "z0w + 1", "w0m", "w0p"),
        *pick("                        ", "z1w", "z1w + 1", "w1m", "w1p"),
        "                    ylo = np.int64(-1)",
        "                continue",
        "            if not has_solid:  # forced, no solid: the row is plain segments of the plane kernel",
        "                if wrap:",
        *add_seg("                    ", "z0w", "z0w + 1", "False", "w0m", "w0p"),
        *add_seg("                ", "zlo", "zhi", "False", "zmo_b", "zpo_b"),
        "                if wrap:",
        *add_seg("                    ", "z1w", "z1w + 1", "False", "w1m", "w1p"),
        "                seg_ptr[y + 1] = nseg",
        "                continue",
        "            # PSM plane: each bulk row cut into chunks of CHUNK cells from zlo; a chunk with a",
        "            # solid cell takes the PSM body (B = 0 on its fluid cells: the blend is then the",
        "            # identity, p + 0 t = p exactly), a chunk without one the plain body; neighbouring",
        "            # chunks of one kind form a segment. Segments are whole vectors (CHUNK = the kernels'",
        "            # vector width), so no segment but a row's last runs a scalar remainder (a scalar PSM",
        "            # cell costs ~25 ns, a vector one ~2). All the rows of the plane go in one call after",
        "            # this loop, on the plane buffers (B is zero but at the solid cells).",
        "            yoff = y * nz",
        "            if wrap:",
        *wrap_cell("                ", "z0w", "w0m", "w0p"),
        "            sy0 = nseg  # chunks merge among themselves, never with a wrap cell",
        "            for zc in range(zlo, zhi, CHUNK):",
        "                zc1 = min(zc + CHUNK, zhi)",
        "                # the chunk's bits (at most two words, masked to the chunk: the last may be short)",
        "                a = np.uint64(yoff + zc)",
        "                o = a & u63",
        "                v = bits[a >> u6] >> o",
        "                if o > u56:",
        "                    v |= bits[(a >> u6) + u1] << (u64 - o)",
        "                msk = full if zc1 - zc == CHUNK else (u1 << np.uint64(zc1 - zc)) - u1",
        "                psm = (v & msk) != u0",
        "                if nseg > sy0 and seg_psm[nseg - 1] == psm:",
        "                    seg_hi[nseg - 1] = zc1",
        "                else:",
        *add_seg("                    ", "zc", "zc1", "psm", "zmo_b", "zpo_b"),
        "            if wrap:",
        *wrap_cell("                ", "z1w", "w1m", "w1p"),
        "            seg_ptr[y + 1] = nseg",
        # the z ends of the bulk rows at non-periodic z faces: two lines per plane, of all its bulk rows
        # (kernels._reflect_line gives the cells of rows 0 and ny - 1 their own link kinds: a resting y
        # wall's rows are bulk rows; each line call costs ~2 us beyond its cells, measured)
        "        if nbulk > 0:",
        "            nl = nbulk",
        "            ysb = ys_bulk[:nl]",
        "            zsl = zsl_all[:nl]",
        "            # buffers of exactly the line's length (contiguous views of the call's buffers)",
        "            bufl = bufl_all[:Q * nl].reshape((Q, nl))",
        "            outl = outl_all[:Q * nl].reshape((Q, nl))",
        "            rhol, uxl = line_all[:nl], line_all[ny:ny + nl]",
        "            uyl, uzl = line_all[2 * ny:2 * ny + nl], line_all[3 * ny:3 * ny + nl]",
        "            usql, uFl = line_all[4 * ny:4 * ny + nl], line_all[5 * ny:5 * ny + nl]",
        "            for ze in (0, nz - 1):",
        "                if ze == nz - 1 and nz == 1:  # one cell deep: its only z end is done",
        "                    break",
        *_general_line("                "),
        "        if has_solid or forced:",
        "            y0 = np.int64(0)",
        f"            plane_mix({g}, x, y0, ny, seg_ptr, seg_lo, seg_hi, seg_psm, seg_zmo, seg_zpo, sp, "
        f"forced, kp,",
        f"                      {psm})",
        "        if has_solid and not bodies:  # the plane's exchange back to its slots",
        "            for gs in range(plane_offs[x], plane_offs[x + 1]):",
        "                cl = np.uintp(slot_cell[gs] - base)",
        "                ex_slot[gs, 0] = sx[cl]",
        "                ex_slot[gs, 1] = sy[cl]",
        "                ex_slot[gs, 2] = sz[cl]",
        "        elif has_solid:  # the plane's entries sum their loads; its u_s buffers cleared",
        *_body_loads("            "),
        "            if 4 * (plane_offs[x + 1] - plane_offs[x]) >= npl:  # dense: whole buffers (memset)",
        "                sx[:] = 0",
        "                sy[:] = 0",
        "                sz[:] = 0",
        "            else:",
        "                for gs in range(plane_offs[x], plane_offs[x + 1]):",
        "                    cl = np.uintp(slot_cell[gs] - base)",
        "                    sx[cl] = 0",
        "                    sy[cl] = 0",
        "                    sz[cl] = 0",
    ]


def callee_stamp() -> str:
    """SHA-256 (first 16 hex) of the sources the generated ``aa_step`` calls into. Numba's cache of a
    function checks only its own file, not its callees': stamping this hash into the generated module
    means a change to kernels.py (or the Numba options) changes the generated file on regeneration
    -- which ``tests/lbm/test_generated.py`` enforces -- and so invalidates the cached ``aa_step``."""
    import hashlib

    here = Path(__file__).parent
    h = hashlib.sha256()
    for name in ("kernels.py", "_numba_noalias.py"):
        h.update((here / name).read_bytes())
    return h.hexdigest()[:16]


def generate(vs: VelocitySet) -> str:
    L = ["# ruff: noqa",
         f'"""GENERATED by solver/lbm/codegen.py for {vs.name} -- do not edit; regenerate with',
         '``python -m solver.lbm.codegen``. Bulk rows of the in-place AA step (see codegen.py)."""', "",
         f"CALLEE_STAMP = {callee_stamp()!r}  # kernels.py + _numba_noalias.py (codegen.callee_stamp)", "",
         "import numpy as np", "from numba import njit", "",
         "from solver.lbm._numba_noalias import ENTRY_OPTIONS, ROW_OPTIONS",
         "from solver.lbm.kernels import (_collide_row, _gather_line, _gather_row, _moments_row,",
         "                                _psm_row, _reflect, _reflect_line, _scatter_line, _scatter_row,",
         "                                LANES, body_loads_plane, body_velocity_plane, bulk_row)", "",
         f"Q = {vs.Q}", f"PRM = {prm_layout(vs)!r}",
         "CHUNK = 8  # PSM/plain segments are whole chunks of CHUNK cells (the vector width, measured)", ""]
    # a forced lattice without solid runs the plane kernels' plain (forced) body: separate forced row
    # kernels ran no faster and cost ~2 s more cold compile per stencil x precision
    kernels = (_row(vs), _plane_mix(vs), _driver(vs))
    for fn in kernels:
        L += ["", *fn, ""]
    return "\n".join(L).rstrip() + "\n"


def module_path(vs: VelocitySet) -> Path:
    return OUT_DIR / f"aa_{vs.name.lower()}.py"


def write_all() -> list[Path]:
    OUT_DIR.mkdir(exist_ok=True)
    init = OUT_DIR / "__init__.py"
    if not init.exists():
        init.write_text('"""Generated bulk kernels (codegen.py); committed for the Numba cache."""\n')
    paths = []
    for vs in (D3Q15, D3Q19):
        path = module_path(vs)
        path.write_text(generate(vs))
        paths.append(path)
    return paths


if __name__ == "__main__":
    for path in write_all():
        print(path)
