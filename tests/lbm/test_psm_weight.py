"""The PSM weight B(phi) the kernels read (psm.PSMField, computed per slot when a list is attached)
equals the readable reference psm.weight in the population dtype (issue 3 item 5; MISSION eq. 12)."""

import numpy as np
import pytest

from solver.lbm.psm import PSMField, weight


@pytest.mark.parametrize("precision", [np.float32, np.float64])
def test_field_takes_b_per_slot_in_the_population_dtype_and_refuses_slots_out_of_plane_order(precision):
    """PSMField.attach_slots computes B(phi) per slot (psm.weight) in the population dtype and keeps
    u_s and the exchange (also in the population dtype) as given, in place; plane offsets that do not
    rise to the slot count, a slot outside its plane and arrays of the wrong type are refused."""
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
    # cell 59 (plane 2) listed in plane 1: refused with the slot and the fix, and no slot kept (the
    # kernels would write outside the plane's arrays)
    why = r"slot 3 is listed in plane x = 1 .* slot_cell\[3\] = 59 .*plane_order"
    with pytest.raises(ValueError, match=why):
        fd.attach_slots(np.array([0, 2, 4, 4]), cells, phi, u, ex)
    assert fd.n_slots == 0 and not fd.plane_weight.any() and not fd.plane_bits.any()
    other = np.float32 if precision == np.float64 else np.float64
    with pytest.raises(ValueError, match=f"u_s must be C-contiguous {np.dtype(precision)}"):
        fd.attach_slots(offs, cells, phi, u.astype(other), ex)
    with pytest.raises(ValueError, match=f"exchange must be C-contiguous {np.dtype(precision)}"):
        fd.attach_slots(offs, cells, phi, u, ex.astype(other))


@pytest.mark.parametrize("weighting", ["paper", "noble_torczynski"])
@pytest.mark.parametrize("precision", [np.float32, np.float64])
def test_the_kernel_weight_equals_the_reference_bit_for_bit(weighting, precision):
    """psm.plane_arrays (what attach_slots runs, without NumPy's temporaries) gives exactly
    psm.weight(...).astype(dtype), per slot and in the plane form: the same float64 operations, one
    rounding; phi at the ends too."""
    from solver.lbm.psm import LANES, plane_arrays

    phi = np.concatenate([[0.0, 1.0, 0.5, 1e-12, 1.0 - 1e-12], np.random.default_rng(3).random(10_000)])
    n = phi.shape[0]
    offs, cells = np.array([0, n]), np.arange(n)  # one plane holding every slot
    for tau in (0.51, 0.6, 1.0, 2.5):
        out = np.empty(n, precision)
        pb = np.zeros((1, n + LANES), precision)
        bits = np.zeros((1, n // 64 + 2), np.uint64)
        plane_arrays(phi, tau, weighting == "noble_torczynski", offs, cells, out, pb, bits)
        expect = weight(phi, tau, weighting).astype(precision)
        np.testing.assert_array_equal(out, expect)
        np.testing.assert_array_equal(pb[0, :n], expect)
        assert np.unpackbits(bits.view(np.uint8), bitorder="little")[:n].all()


def _plane_form(shape, cells, b, dtype):
    """The kernels' per-plane B and solid bits of slots at flat ``cells`` with B ``b``, by NumPy."""
    nx, npl = shape[0], shape[1] * shape[2]
    pb = np.zeros((nx, npl), dtype)
    bits = np.zeros((nx, npl), bool)
    x, c = np.divmod(cells, npl)
    pb[x, c] = b
    bits[x, c] = True
    return pb, bits


def _unpack(words, npl):
    return np.unpackbits(words.view(np.uint8), axis=1, bitorder="little")[:, :npl].astype(bool)


@pytest.mark.parametrize("precision", [np.float32, np.float64])
def test_the_plane_form_follows_each_attached_list_and_steps_as_a_fresh_field(precision):
    """The field keeps B and the solid bits per plane between steps (PSMField.plane_weight, plane_bits,
    filled once per list): after a second list is attached, the first list's cells are fluid again
    (B = 0, bit clear) in planes the second list leaves empty too, and a step with the re-attached
    field gives exactly the populations of a field that only ever held the second list."""
    from solver.lbm import Fluid, Solid
    from solver.lbm.psm import plane_order

    shape = (6, 5, 19)  # 95 cells a plane: the bits of a plane end inside a word
    rng = np.random.default_rng(7)
    lists = []
    for planes in ((0, 1, 2, 3), (2, 4)):  # the second list leaves planes 0, 1 and 3 empty
        index = np.full(shape, -1, np.int32)
        mask = np.zeros(shape, bool)
        mask[list(planes)] = rng.random((len(planes), *shape[1:])) < 0.4
        index[mask] = np.arange(mask.sum(), dtype=np.int32)
        m = int(mask.sum())
        lists.append(Solid(index, rng.random(m), 0.01 * rng.standard_normal((m, 3)), np.zeros((m, 3))))
    fl = Fluid(shape, stencil="D3Q19", collision="TRT", tau=0.7, precision=np.dtype(precision).name)
    rho = 1.0 + 0.01 * rng.standard_normal(shape)
    fl.set_equilibrium(rho, 0.02 * rng.standard_normal((3, *shape)))
    f0, parity = fl.aa_state()
    kept = fl.psm_field()
    for s in lists:
        offs, cells, slots = plane_order(s.index)
        kept.index[...] = s.index
        kept.attach_slots(offs, cells, s.phi[slots], s.velocity[slots].astype(precision),
                          np.zeros((cells.size, 3), precision))
        pb, bits = _plane_form(shape, cells, kept.weight, precision)
        npl = shape[1] * shape[2]
        np.testing.assert_array_equal(kept.plane_weight[:, :npl], pb)
        assert not kept.plane_weight[:, npl:].any()
        np.testing.assert_array_equal(_unpack(kept.plane_bits, npl), bits)
        assert not _unpack(kept.plane_bits, kept.plane_bits.shape[1] * 64)[:, npl:].any()
    for _ in range(2):  # both AA parities
        fl.step(1, solid=kept)
    f_kept = fl.aa_state()[0].copy()
    fl.load_aa_state(f0, parity)
    fresh, _ = fl.field_of(lists[1])
    fl.step(2, solid=fresh)
    np.testing.assert_array_equal(fl.aa_state()[0], f_kept)
    np.testing.assert_array_equal(kept.exchange, fresh.exchange)
