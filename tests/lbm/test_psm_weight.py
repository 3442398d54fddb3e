"""The PSM weight B(phi) the kernels read (psm.PSMField, computed per slot when a list is attached)
equals the readable reference psm.weight in the population dtype (issue 3 item 5; MISSION eq. 12)."""

import numpy as np
import pytest

from solver.lbm.psm import PSMField, weight


@pytest.mark.parametrize("precision", [np.float32, np.float64])
def test_field_takes_b_per_slot_in_the_population_dtype_and_refuses_slots_out_of_plane_order(precision):
    """PSMField.attach_slots computes B(phi) per slot (psm.weight) in the population dtype and keeps
    u_s and the exchange (also in the population dtype) as given, in place; plane offsets that do not
    rise to the slot count and arrays of the wrong type are refused."""
    shape = (3, 4, 5)
    cells = np.array([0, 7, 33, 59])
    offs = np.array([0, 2, 3, 4])  # planes of 20 cells: cells 0, 7 | 33 | 59
    phi = np.array([0.0, 0.3, 0.9, 1.0])
    u = (np.arange(12, dtype=np.float64).reshape(4, 3) * 1e-3).astype(precision)
    ex = np.zeros((4, 3), precision)
    fd = PSMField(shape, precision, True, 0.6)
    fd.attach_slots(offs, cells, phi, u, ex)
    np.testing.assert_array_equal(fd.weight, weight(phi, 0.6, "noble_torczynski").astype(precision))
    assert fd.weight.dtype == precision and fd.u_s is u and fd.exchange is ex
    with pytest.raises(ValueError, match="plane_offs must rise"):
        fd.attach_slots(np.array([0, 2, 3, 5]), cells, phi, u, ex)
    other = np.float32 if precision == np.float64 else np.float64
    with pytest.raises(ValueError, match=f"u_s must be C-contiguous {np.dtype(precision)}"):
        fd.attach_slots(offs, cells, phi, u.astype(other), ex)
    with pytest.raises(ValueError, match=f"exchange must be C-contiguous {np.dtype(precision)}"):
        fd.attach_slots(offs, cells, phi, u, ex.astype(other))


@pytest.mark.parametrize("weighting", ["paper", "noble_torczynski"])
@pytest.mark.parametrize("precision", [np.float32, np.float64])
def test_the_kernel_weight_equals_the_reference_bit_for_bit(weighting, precision):
    """psm.psm_weight (what attach_slots runs, without NumPy's temporaries) gives exactly
    psm.weight(...).astype(dtype): the same float64 operations, one rounding; phi at the ends too."""
    from solver.lbm.psm import psm_weight

    phi = np.concatenate([[0.0, 1.0, 0.5, 1e-12, 1.0 - 1e-12], np.random.default_rng(3).random(10_000)])
    for tau in (0.51, 0.6, 1.0, 2.5):
        out = np.empty(phi.shape[0], precision)
        psm_weight(phi, tau, weighting == "noble_torczynski", out)
        np.testing.assert_array_equal(out, weight(phi, tau, weighting).astype(precision))
