"""The coupling's PSM field (solver.lbm.psm.PSMField) against the compact solid list.

The coupled step hands the LBM the mapper's list as a field (slots in x-plane order, B from phi at
each map) with its rigid bodies attached (``PSMField.attach_bodies``): each plane of the step forms
u_s in its plane buffers from the particles' velocities and spins on the mapper's (particle, cell)
pairs, its fluid cells blending with B = 0, and sums each entry's force and torque from the exchange
in cache. That must be exactly the step the compact list gives (``Fluid.step(solid=(index, phi, u_s,
exchange))``, tested against the NumPy reference in tests/lbm) with u_s refreshed by the mapper's own
kernel (``SolidMapper.update_velocity``) and the loads summed by ``forces.hydrodynamic_loads``: the
same sums in the same order, so the same populations and the same loads, bit for bit, also after
re-maps and u_s refreshes.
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
        np.testing.assert_array_equal(a, b)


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
