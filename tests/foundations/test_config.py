"""Scene configuration: round trip, refusals with readable messages, malformed input never crashes."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from solver.config import ConfigError, Scene, dump_yaml, load_scene, validate
from solver.units import derive_numerics

SCENES = sorted((Path(__file__).parents[2] / "config" / "scenes").glob("*.yaml"))


def base() -> dict:
    return yaml.safe_load((Path(__file__).parents[2] / "config/scenes/seepage_column.yaml").read_text())


@pytest.mark.parametrize("path", SCENES, ids=lambda p: p.stem)
def test_example_scenes_pass_check(path):
    derive_numerics(load_scene(path))


@pytest.mark.parametrize("path", SCENES, ids=lambda p: p.stem)
def test_yaml_round_trip_is_identity(path):
    scene = load_scene(path)
    again = validate(Scene, yaml.safe_load(dump_yaml(scene)))
    assert again == scene
    assert dump_yaml(again) == dump_yaml(scene)


def test_unknown_key_is_an_error_naming_it():
    d = base()
    d["fluid"]["viscosity"] = 1e-6  # typo for viscosity_m2_s
    with pytest.raises(ConfigError) as e:
        validate(Scene, d)
    assert any("fluid.viscosity" in m and "unknown key" in m for m in e.value.messages)


def test_every_problem_reported_at_once():
    d = base()
    d["fluid"]["density_kg_m3"] = -1.0
    d["numerics"]["stencil"] = "D3Q27"
    del d["run"]
    with pytest.raises(ConfigError) as e:
        validate(Scene, d)
    text = "\n".join(e.value.messages)
    assert "fluid.density_kg_m3 = -1.0" in text
    assert "numerics.stencil = 'D3Q27'" in text
    assert "run: required field is missing" in text


def test_range_and_type_errors_name_the_fix():
    """pydantic's generic errors get the fix appended: the bound to respect, the kind of value to give;
    a tuple given too few values says so instead of 'item 2: required field is missing'."""
    d = base()
    d["fluid"]["density_kg_m3"] = -1.0
    d["run"]["duration_s"] = "long"
    d["domain"]["size_m"] = d["domain"]["size_m"][:2]
    with pytest.raises(ConfigError) as e:
        validate(Scene, d)
    text = "\n".join(e.value.messages)
    assert "fluid.density_kg_m3 = -1.0: Input should be greater than 0; use a value > 0" in text
    assert "run.duration_s = 'long'" in text and "give a number (e.g. 0.5)" in text
    assert "domain.size_m: too few values (item 2 is missing); give all of them" in text


def test_periodic_face_needs_periodic_partner():
    d = base()
    d["domain"]["faces"]["x_max"] = {"kind": "wall"}
    with pytest.raises(ConfigError) as e:
        validate(Scene, d)
    assert "x_min is 'periodic' but x_max is 'wall'" in str(e.value)


# --------------------------------------------------------------------------- malformed scenes (hypothesis)
LEAVES = [
    ("fluid", "density_kg_m3"),
    ("fluid", "viscosity_m2_s"),
    ("numerics", "cells_per_diameter"),
    ("run", "duration_s"),
    ("run", "output_interval_s"),
    ("domain", "size_m"),
    ("gravity_m_s2",),
    ("contact", "particle_particle", "kn_n_m"),
    ("contact", "particle_wall", "friction"),
    ("particles", "pack", "n_particles"),
    ("particles", "pack", "diameter_m"),
    ("numerics", "stencil"),
    ("domain", "faces", "z_min"),
]
BAD_VALUES = st.one_of(
    st.just(math.nan), st.just(math.inf), st.just(-math.inf), st.just(0.0), st.just(-1.0),
    st.just(None), st.just("abc"), st.just([]), st.just({}), st.just([1.0, 2.0]),
    st.floats(max_value=0.0), st.text(max_size=5), st.integers(max_value=0),
)


def _set(d, path, value):
    """Apply one edit; an edit whose parent an earlier edit already removed or replaced is skipped."""
    for key in path[:-1]:
        if not isinstance(d, dict) or key not in d:
            return
        d = d[key]
    if not isinstance(d, dict):
        return
    if value is _DELETE:
        d.pop(path[-1], None)
    else:
        d[path[-1]] = value


_DELETE = object()


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    edits=st.lists(
        st.tuples(st.sampled_from(LEAVES), st.one_of(BAD_VALUES, st.just(_DELETE))), min_size=1, max_size=3
    ),
    extra=st.one_of(st.none(), st.sampled_from(["fluid", "numerics", "run", "domain", ""])),
)
def test_malformed_scene_gives_clean_error(edits, extra):
    """Wrong types, non-positive sizes, NaN/inf, missing sections, unknown keys: always ConfigError."""
    d = copy.deepcopy(base())
    for path, value in edits:
        _set(d, path, value)
    if extra is not None:
        (d[extra] if extra else d)["unexpected_key"] = 1
    try:
        scene = validate(Scene, d)
        derive_numerics(scene)
    except ConfigError as exc:
        assert exc.messages and all(isinstance(m, str) and m for m in exc.messages)
        return
    # a value that happened to be valid (e.g. an integer where a float goes) is fine only if it
    # really is a legal scene; nothing may slip through as NaN/inf
    dumped = yaml.safe_dump(scene.model_dump(mode="json"))
    assert ".nan" not in dumped and ".inf" not in dumped


@pytest.mark.parametrize(
    "section,key,value",
    [("fluid", "density_kg_m3", float("nan")), ("fluid", "viscosity_m2_s", float("inf")),
     ("run", "duration_s", 0.0)],
)
def test_non_finite_and_zero_refused(section, key, value):
    d = base()
    d[section][key] = value
    with pytest.raises(ConfigError) as e:
        validate(Scene, d)
    assert f"{section}.{key}" in str(e.value)
