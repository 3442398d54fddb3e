"""Solid fraction phi from spheres: volume, reference agreement, periodic wrap, shared cells."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from solver.coupling.solid_fraction import SolidMapper, map_solid, solid_fraction_reference

SPHERE = 4.0 / 3.0 * np.pi


def random_centres(n, lo, hi, seed=0):
    return np.random.default_rng(seed).uniform(lo, hi, (n, 3))


def test_overlap_total_equals_sphere_volume_within_1pct():
    """Sum of the overlap fractions = sphere volume / dx^3 (issue 5: within ~1% at 8 cells/d)."""
    r = 4.0  # 8 cells per diameter
    for x in random_centres(25, 9.0, 11.0):
        sl = map_solid((20, 20, 20), (False,) * 3, x[None], [r], method="overlap")
        assert sl.phi.sum() == pytest.approx(SPHERE * r**3, rel=0.01)


def test_linear_total_exceeds_volume_by_the_ramp_integral():
    """Linear phi = clip(R + 1/2 - d, 0, 1): integrating the ramp over the shell gives an excess of
    4 pi R / 12 cells, i.e. a relative error 1 / (4 R^2) (1.56% at R = 4; see module docstring).
    Tolerance 0.3% absolute: the lattice sampling noise of the shell measured over random offsets."""
    r = 4.0
    errs = []
    for x in random_centres(25, 9.0, 11.0, seed=3):
        sl = map_solid((20, 20, 20), (False,) * 3, x[None], [r], method="linear")
        errs.append(sl.phi.sum() / (SPHERE * r**3) - 1.0)
    assert np.mean(errs) == pytest.approx(1.0 / (4.0 * r**2), abs=0.003)


@pytest.mark.parametrize("method", ["linear", "overlap"])
def test_kernel_matches_reference(method):
    """Numba kernel == NumPy reference (phi, u_s) to round-off: overlapping spheres, mixed periodicity."""
    rng = np.random.default_rng(1)
    n = 7
    x = rng.uniform(-1.0, 13.0, (n, 3))
    r = rng.uniform(1.5, 4.0, n)
    v = rng.normal(size=(n, 3)) * 0.01
    w = rng.normal(size=(n, 3)) * 0.001
    shape, periodic = (12, 10, 11), (True, False, True)
    sl = map_solid(shape, periodic, x, r, v, w, method=method)
    phi, u_s, raw, _ = solid_fraction_reference(shape, periodic, x, r, v, w, method=method)
    np.testing.assert_allclose(sl.dense_phi(), phi, rtol=0, atol=1e-13)
    mask = sl.index >= 0
    assert not np.any((raw > 0) & ~mask), "a cell with phi > 0 has no slot"
    dense_us = np.zeros(shape + (3,))
    dense_us[mask] = sl.u_s[sl.index[mask]]
    np.testing.assert_allclose(dense_us, u_s, rtol=0, atol=1e-14)


def test_rigid_body_solid_velocity():
    """u_s = v + omega x (x_c - x_p) in cells of one particle."""
    x = np.array([[7.3, 6.1, 8.4]])
    v = np.array([[0.01, -0.02, 0.005]])
    w = np.array([[0.001, 0.002, -0.003]])
    sl = map_solid((16, 16, 16), (False,) * 3, x, [3.0], v, w)
    cells = np.stack(np.unravel_index(sl.slot_cell, (16, 16, 16)), -1) + 0.5
    has = sl.phi_sum > 0  # (zero-phi corner slots carry u_s = 0 and no weight)
    np.testing.assert_allclose(sl.u_s[has], (v + np.cross(w, cells - x))[has], atol=1e-15)


@pytest.mark.parametrize("method", ["linear", "overlap"])
def test_periodic_wrap_is_translation_invariant(method):
    """A sphere across a periodic corner has the same phi field as at the centre, shifted by whole cells."""
    shape = (16, 14, 12)
    centre = np.array([[8.3, 7.2, 6.7]])
    shift = np.array([8, 7, 6])
    a = map_solid(shape, (True,) * 3, centre, [3.5], method=method).dense_phi()
    b = map_solid(shape, (True,) * 3, centre - shift, [3.5], method=method).dense_phi()
    np.testing.assert_allclose(np.roll(a, -shift, axis=(0, 1, 2)), b, atol=1e-13)


def test_sphere_wider_than_periodic_box_counts_every_image():
    """A sphere of diameter 1.05 L in a periodic box: the images overlap; the capped sum equals
    min(sum over images, 1) cell by cell (reference sums the images explicitly)."""
    shape = (8, 8, 8)
    x, r = np.array([[4.0, 4.0, 4.0]]), np.array([4.2])
    sl = map_solid(shape, (True,) * 3, x, r)
    phi, _, raw, _ = solid_fraction_reference(shape, (True,) * 3, x, r)
    assert raw.max() > 1.0  # images really overlap somewhere
    np.testing.assert_allclose(sl.dense_phi(), phi, atol=1e-13)


def test_shared_cells_capped_and_weights_sum_to_one():
    """Two overlapping spheres: phi <= 1 everywhere and the owner weights of every slot sum to 1."""
    x = np.array([[8.0, 8.0, 8.0], [13.5, 8.2, 8.1]])
    sl = map_solid((24, 16, 16), (False,) * 3, x, [3.0, 3.0])
    assert sl.phi.max() <= 1.0 and (sl.owners > 1).any()
    slot, part, wgt = sl.owner_pairs()
    total = np.bincount(slot, weights=wgt, minlength=sl.n_slots)
    has = sl.phi_sum > 0
    np.testing.assert_allclose(total[has], 1.0, atol=1e-13)


def test_mapper_reuse_equals_fresh_map():
    """Reusing a mapper (only the previous cells are reset) gives the same list as a fresh lattice."""
    shape, periodic = (20, 18, 16), (True, True, False)
    m = SolidMapper(shape, periodic)
    m.map(random_centres(5, 3, 13, seed=4), np.full(5, 3.0))
    x2 = random_centres(5, 3, 13, seed=5)
    a = m.map(x2, np.full(5, 3.0))
    b = map_solid(shape, periodic, x2, np.full(5, 3.0))
    np.testing.assert_array_equal(a.index, b.index)
    np.testing.assert_array_equal(a.phi, b.phi)


def test_same_result_for_any_thread_count():
    """Slot numbering and values are identical with 1 and 2 threads (determinism)."""
    x = random_centres(30, 0, 30, seed=6)
    r = np.full(30, 3.0)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = map_solid((30, 30, 30), (True,) * 3, x, r)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        b = map_solid((30, 30, 30), (True,) * 3, x, r)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(a.index, b.index)
    np.testing.assert_array_equal(a.phi, b.phi)
    np.testing.assert_array_equal(a.u_s, b.u_s)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="method"):
        SolidMapper((4, 4, 4), (True,) * 3, method="exact")
    with pytest.raises(ValueError, match="NaN"):
        map_solid((8, 8, 8), (True,) * 3, np.array([[np.nan, 1, 1]]), [2.0])


@pytest.mark.parametrize("method", ["linear", "overlap"])
def test_velocity_update_on_a_standing_map_equals_a_fresh_map(method):
    """u_s refreshed from new velocities on the stored pairs (SolidMapper.update_velocity, used between
    re-maps) equals the u_s of a fresh map at the same positions, to round-off: shared cells, periodic
    images and spin included."""
    shape, periodic = (20, 18, 16), (True, True, False)
    rng = np.random.default_rng(11)
    x = np.array([[3.0, 9.0, 8.0], [8.2, 9.1, 8.3], [18.5, 2.0, 7.7]])  # a contact; an image across x and y
    r = np.full(3, 3.0)
    m = SolidMapper(shape, periodic, method)
    s = m.map(x, r, rng.normal(0, 0.01, (3, 3)), rng.normal(0, 0.002, (3, 3)))
    v2, w2 = rng.normal(0, 0.01, (3, 3)), rng.normal(0, 0.002, (3, 3))
    m.update_velocity(s, v2, w2)
    fresh = map_solid(shape, periodic, x, r, v2, w2, method=method)
    assert (s.owners > 1).any()
    np.testing.assert_array_equal(s.index, fresh.index)
    np.testing.assert_allclose(s.u_s, fresh.u_s, rtol=0, atol=1e-15)


def test_map_without_velocities_is_the_same_geometry_at_rest():
    """A map without v and w (the coupled step's: it forms u_s inside the LBM step) skips the velocity
    sums: slots, phi, pairs and shares are those of a map with velocities bit for bit, and u_s is 0
    (spheres at rest) -- also after a map of moving spheres on the same mapper left its sums."""
    shape, periodic = (20, 18, 16), (True, True, False)
    rng = np.random.default_rng(5)
    x = np.array([[3.0, 9.0, 8.0], [8.2, 9.1, 8.3], [18.5, 2.0, 7.7]])
    r = np.full(3, 3.0)
    moving = SolidMapper(shape, periodic).map(x, r, rng.normal(0, 0.01, (3, 3)), rng.normal(0, 0.002, (3, 3)))
    mp = SolidMapper(shape, periodic)
    mp.map(x + 0.3, r, rng.normal(0, 0.01, (3, 3)), rng.normal(0, 0.002, (3, 3)))
    rest = mp.map(x, r)
    assert (rest.owners > 1).any() and np.abs(moving.u_s).max() > 0
    for name in ("index", "phi", "phi_sum", "owners", "slot_cell", "ent_n"):
        np.testing.assert_array_equal(getattr(rest, name), getattr(moving, name), err_msg=name)
    used = np.concatenate([np.arange(o, o + n) for o, n in zip(rest.ent_off[:-1], rest.ent_n, strict=True)])
    for name in ("pair_slot", "pair_w", "pair_j", "pair_k"):  # (the gaps between entries unused)
        np.testing.assert_array_equal(getattr(rest, name)[used], getattr(moving, name)[used], err_msg=name)
    assert not rest.u_s.any()


MAP_CHILD = """
import sys
import numpy as np
from solver.coupling.solid_fraction import map_solid
rng = np.random.default_rng(3)
x = rng.uniform(0.0, 24.0, (40, 3))
sl = map_solid((24, 24, 24), (True, True, False), x, np.full(40, 3.95))
used = np.concatenate([np.arange(o, o + n) for o, n in zip(sl.ent_off[:-1], sl.ent_n, strict=True)])
np.save(sys.argv[1], np.concatenate([sl.phi, sl.pair_w[used]]))
"""


def test_map_is_the_same_bits_in_a_cold_and_a_warm_process(tmp_path):
    """Determinism across processes: the overlap map of the same spheres is bit for bit the same in a
    process that compiles the mapper (an empty Numba cache) and in one that loads it from the cache.
    Fails with a reassociated chord sum (session 21: phi differed by 2e-16, and with it every coupled
    run's shares and trajectories, between a first and a second run of a scene)."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    out = []
    for k in ("cold", "warm"):
        f = tmp_path / f"{k}.npy"
        subprocess.run([sys.executable, "-c", MAP_CHILD, str(f)], env=env, check=True)
        out.append(np.load(f))
    assert out[0].size > 1000
    np.testing.assert_array_equal(out[0], out[1])
