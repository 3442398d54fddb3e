"""The coupling's PSM field (solver.lbm.psm.PSMField) against the compact solid list.

The coupled step hands the LBM the mapper's list as a field (slots in x-plane order, B from phi at
each map) with its rigid bodies attached (``PSMField.attach_bodies``): each plane of the step forms
u_s in its plane buffers from the particles' velocities and spins on the mapper's (particle, cell)
pairs, its fluid cells blending with B = 0, and sums each entry's force and torque from the exchange
in cache. That must be exactly the step the compact list gives (``Fluid.step(solid=(index, phi, u_s,
exchange))``, tested against the NumPy reference in tests/lbm) with u_s refreshed by the mapper's own
kernel (``SolidMapper.update_velocity``) and the loads summed by ``forces.hydrodynamic_loads``: u_s
the same sums in the same order, so the same populations bit for bit, also after re-maps and u_s
refreshes; the loads the same terms summed per vector lane (kernels.body_loads_plane) instead of
pair by pair, so equal to round-off: a reordered float64 sum of n terms differs by at most
~n eps sum|terms| (Higham 2002, eq. 4.4), here a few hundred pairs a particle, so 1e-12 of the largest
load is a bound with room (seen: 2e-16 relative).
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from solver.config import Scene, validate
from solver.coupling.forces import entry_loads, hydrodynamic_loads
from solver.coupling.run import build
from solver.lbm.psm import weight

from .scenes import periodic_free


def two_spheres():
    """periodic_free with a second sphere 0.05 d from the first, moving and spinning otherwise: cells
    shared by two particles (shares w_pc < 1)."""
    sc = periodic_free(velocity=(0.02, -0.01, 0.03), spin=(3.0, -2.0, 1.0))
    a = sc["particles"]["spheres"][0]
    b = copy.deepcopy(a)
    b["centre_m"] = [a["centre_m"][0] + 1.05 * a["diameter_m"], *a["centre_m"][1:]]
    b["velocity_m_s"] = [0.01, 0.02, -0.02]
    b["angular_velocity_rad_s"] = [-1.0, 2.0, 4.0]
    sc["particles"]["spheres"].append(b)
    return sc


@pytest.mark.parametrize("precision", ["float64", "float32"])
@pytest.mark.parametrize("remap", [0.0, 0.05])
def test_coupled_field_step_equals_the_solid_list_step_after_remaps(remap, precision):
    sc = two_spheres()  # crosses cells, spins, shares cells
    sc["numerics"]["remap_displacement_cells"] = remap
    sc["numerics"]["velocity_scale_m_s"] = 0.05
    sc["numerics"]["precision"] = precision
    _, _, coupled, _ = build(validate(Scene, sc))
    for _ in range(12):
        coupled.step()
    assert coupled.remaps > 2  # the particle has moved on: cells it left hold stale B, u_s
    s, fd, fl = coupled.solid, coupled.field, coupled.fluid
    assert fd.bodies is not None and np.abs(coupled._w).max() > 0 and s.owners.max() == 2
    np.testing.assert_array_equal(fd.weight, weight(s.phi, fl.tau, fl.weighting).astype(fl.dtype))
    f0, parity = fl.aa_state()
    fl.step(1, solid=fd)
    f_field = fl.aa_state()[0]
    loads_field = entry_loads(s, fd.bodies[-1])
    fl.load_aa_state(f0, parity)
    coupled.mapper.update_velocity(s, coupled._v, coupled._w)  # u_s of the same motion, in the list
    exchange = np.zeros((s.n_slots, 3))
    fl.step(1, solid=(s.index, s.phi, s.u_s, exchange))
    np.testing.assert_array_equal(fl.aa_state()[0], f_field)
    loads_list = hydrodynamic_loads(s, exchange)
    assert np.abs(loads_list[0]).max() > 0 and np.abs(loads_list[1]).max() > 0
    for a, b in zip(loads_field, loads_list, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max())


def test_slots_out_of_plane_order_are_refused():
    _, _, coupled, _ = build(validate(Scene, periodic_free()))
    s, fd = coupled.solid, coupled.field
    bad = s.plane_offs.copy()
    bad[-1] += 1
    with pytest.raises(ValueError, match="plane_offs must rise"):
        fd.attach_slots(bad, s.slot_cell, s.phi, s.u_s, fd.exchange)
    other = np.float32 if fd.dtype == np.float64 else np.float64  # u_s is in the population dtype
    with pytest.raises(ValueError, match=f"u_s must be C-contiguous {fd.dtype}"):
        fd.attach_slots(s.plane_offs, s.slot_cell, s.phi, s.u_s.astype(other), fd.exchange)


def test_a_mapper_of_another_dtype_than_the_lattice_is_refused():
    """The LBM step reads the mapper's u_s in place, in the population dtype: a mapper storing u_s in
    another dtype is refused when the coupled step is made, with the fix in the message."""
    from solver.coupling.solid_fraction import SolidMapper
    from solver.coupling.step import CoupledStep

    _, units, coupled, particles = build(validate(Scene, periodic_free()))
    fl = coupled.fluid
    other = np.float64 if np.dtype(fl.dtype) == np.float32 else np.float32
    mapper = SolidMapper(fl.shape, (True,) * 3, us_dtype=other)
    with pytest.raises(ValueError, match=r"us_dtype=fluid\.dtype"):
        CoupledStep(fl, particles, units, mapper)
    with pytest.raises(ValueError, match="us_dtype=int32"):
        SolidMapper(fl.shape, (True,) * 3, us_dtype=np.int32)


def test_body_runs_hold_every_pair_once_on_its_cell():
    """psm.body_runs: the runs of LANES lanes the step's rigid-body passes read hold each (particle,
    cell) pair of the map exactly once, at its plane cell, unwrapped indices and share; the padding
    lanes have share 0. Checked on two spheres sharing cells, one crossing the periodic z wrap."""
    from solver.lbm.kernels import LANES

    sc = two_spheres()
    for sph in sc["particles"]["spheres"]:  # on the periodic z boundary: runs split there
        sph["centre_m"][2] = 0.0
    _, _, coupled, _ = build(validate(Scene, sc))
    s, fd = coupled.solid, coupled.field
    _, _, _, ptr, ent_p, _, ent_r, meta, rw, _ = fd.bodies
    nx, ny, nz = fd.shape
    want, got = [], []
    for i in range(nx):
        for e in range(ptr[i], ptr[i + 1]):
            for q in range(s.ent_off[e], s.ent_off[e] + s.ent_n[e]):
                cl = int(fd.slot_cell[s.pair_slot[q]] - i * ny * nz)
                want.append((e, cl, int(s.pair_j[q]), int(s.pair_k[q]), float(s.pair_w[q])))
            for r in range(ent_r[e, 0], ent_r[e, 1]):
                n = int(np.count_nonzero(rw[r]))
                assert n >= 1 and np.all(rw[r, n:] == 0.0)  # real lanes first, then padding
                got += [(e, int(meta[r, 0]) + t, int(meta[r, 1]), int(meta[r, 2]) + t, float(rw[r, t]))
                        for t in range(n)]
                assert int(meta[r, 0]) % nz + n <= nz  # a run never wraps z
    assert rw.shape[1] == LANES and sorted(got) == sorted(want) and len(got) == len(want)
    used = np.concatenate([np.arange(a, b) for a, b in ent_r])
    assert len(got) > 0 and len(used) < len(got)  # runs hold several pairs each
    assert 0 < np.count_nonzero(np.any((rw[used] > 0) & (rw[used] < 1), axis=1))  # shared cells among them


def test_a_planes_runs_are_packed_entry_after_entry():
    """psm.plane_runs_start: a plane's runs follow each other from its first entry's first pair's row
    on, so the step's rigid-body passes read them as one stream (with gaps between entries they took
    twice as long on the paper's bed, measured), and stay inside the plane's own pair rows (the planes
    are cut in parallel)."""
    _, _, coupled, _ = build(validate(Scene, two_spheres()))
    s, fd = coupled.solid, coupled.field
    ptr, ent_r = fd.bodies[3], fd.bodies[6]
    nonempty = 0
    for i in range(fd.shape[0]):
        e0, e1 = int(ptr[i]), int(ptr[i + 1])
        if e1 == e0:
            continue
        nonempty += 1
        assert ent_r[e0, 0] == s.ent_off[e0]
        assert np.all(ent_r[e0 + 1:e1, 0] == ent_r[e0:e1 - 1, 1])
        assert ent_r[e1 - 1, 1] <= s.ent_off[e1 - 1] + s.ent_n[e1 - 1]
    assert nonempty > 1 and np.any(ptr[1:] - ptr[:-1] > 1)  # planes with several entries among them


def test_a_pair_outside_its_plane_is_refused():
    """attach_bodies refuses a pair whose slot is not a cell of its entry's plane (the step would
    write another plane's buffer cells), naming the entry and particle."""
    _, _, coupled, _ = build(validate(Scene, periodic_free()))
    s, fd = coupled.solid, coupled.field
    e = int(np.flatnonzero(s.ent_n)[0])  # the first entry with pairs, on plane i
    bad = s.pair_slot.copy()
    i = int(np.searchsorted(s.ptr, e, side="right") - 1)
    bad[s.ent_off[e]] = s.plane_offs[i + 1] % s.n_slots  # a slot of the next plane
    with pytest.raises(ValueError, match=f"entry {e} .*not a cell of its plane"):
        fd.attach_bodies(s.x, coupled._v, coupled._w, s.ptr, s.ent_p, s.ent_ii, s.ent_off, s.ent_n, bad,
                         s.pair_w, s.pair_j, s.pair_k, coupled._part6[:len(s.ent_p)])


def test_mapper_runs_equal_the_separate_cut():
    """The coupled step's mapper cuts the pairs into runs in its compaction pass (SolidMapper(...,
    runs=True), SolidList.runs); they are psm.body_runs's runs of the same list bit for bit (entry
    ranges, cells, indices, shares, padding), on spheres sharing cells across the periodic z wrap."""
    from solver.lbm.psm import body_runs

    sc = two_spheres()
    for sph in sc["particles"]["spheres"]:
        sph["centre_m"][2] = 0.0
    _, _, coupled, _ = build(validate(Scene, sc))
    s, fd = coupled.solid, coupled.field
    assert s.runs is not None and fd.bodies[6] is s.runs[0]  # the step reads the mapper's runs
    ent_r, meta, rw, bad = body_runs(s.ptr, s.ent_off, s.ent_n, s.pair_slot, s.pair_w, s.pair_j, s.pair_k,
                                     fd.slot_cell, fd.shape[1] * fd.shape[2])
    assert bad == -1
    np.testing.assert_array_equal(s.runs[0], ent_r)
    used = np.concatenate([np.arange(a, b) for a, b in ent_r])
    np.testing.assert_array_equal(s.runs[1][used], meta[used])
    np.testing.assert_array_equal(s.runs[2][used], rw[used])


def test_given_runs_outside_the_plane_are_refused():
    """attach_bodies with runs given (the mapper's) checks that every run starts inside the plane and
    its rows exist: a run moved past the plane's cells is refused, naming the entry."""
    _, _, coupled, _ = build(validate(Scene, periodic_free()))
    s, fd = coupled.solid, coupled.field
    ent_r, meta, rw = (a.copy() for a in s.runs)
    e = int(np.flatnonzero(ent_r[:, 1] > ent_r[:, 0])[0])
    meta[ent_r[e, 0], 0] = fd.shape[1] * fd.shape[2]  # one past the plane's last cell
    args = (s.x, coupled._v, coupled._w, s.ptr, s.ent_p, s.ent_ii, s.ent_off, s.ent_n, s.pair_slot, s.pair_w,
            s.pair_j, s.pair_k, coupled._part6[:len(s.ent_p)])
    with pytest.raises(ValueError, match=f"entry {e} .*not a cell of its plane"):
        fd.attach_bodies(*args, runs=(ent_r, meta, rw))
    with pytest.raises(ValueError, match="runs' meta must be C-contiguous int32"):
        fd.attach_bodies(*args, runs=(ent_r, meta.astype(np.int64), rw))
