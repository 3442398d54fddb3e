"""Measured hydraulic gradient and Darcy velocity (analysis/gradient.py)."""

import numpy as np
import pytest

from analysis.gradient import (
    MIN_INTERIOR_SLICES,
    darcy_velocity,
    interior_gradient,
    interpolate_profile,
    measured_gradient,
    permeability,
)

RHO_F, G = 998.2, 9.81


@pytest.mark.parametrize("i", [0.0, 0.5, 0.987, 1.3])
def test_linear_excess_pressure_gives_the_gradient_exactly(i):
    dx = 0.0025
    z = (np.arange(80) + 0.5) * dx
    z_b, z_t = 0.0, 0.1013  # bed bottom half a cell below the first slice, top between slices
    p = 123.0 + i * RHO_F * G * (z_t - z)  # any offset: only the difference matters
    got = measured_gradient(z, p[None, :], [z_b], [z_t], RHO_F, G)
    assert got[0] == pytest.approx(i, rel=1e-12, abs=1e-14)


def test_free_fluid_outside_the_bed_is_not_counted():
    """Head loss only inside the bed (flat pressure above/below): the domain-wide gradient is smaller,
    the across-bed one is recovered to the interpolation error at the kinks.

    With the kinks on slice faces (worst case), interpolating halfway between a flat and a sloped
    slice misses the head by slope * dx/4 at each end: |i_meas - i| <= i dx / (2 L)."""
    dx = 0.001
    z = (np.arange(300) + 0.5) * dx
    z_b, z_t, i = 0.05, 0.15, 0.8
    p = i * RHO_F * G * (z_t - np.clip(z, z_b, z_t))
    got = measured_gradient(z, p, z_b, z_t, RHO_F, G)[0]
    bound = i * dx / (2 * (z_t - z_b))
    assert abs(got - i) <= bound * (1 + 1e-9)
    assert got < i  # the kinks can only flatten the interpolated profile
    domain = (p[0] - p[-1]) / (RHO_F * G * (z[-1] - z[0]))
    assert domain < 0.4


def test_interpolation_refuses_heights_far_outside_the_slices():
    z = np.array([0.1, 0.2, 0.3])
    assert interpolate_profile(z, np.array([1.0, 2.0, 3.0]), 0.05) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="outside the fluid slices"):
        interpolate_profile(z, np.array([1.0, 2.0, 3.0]), -0.2)


def test_darcy_velocity_averages_slices_inside_the_bed():
    z = np.linspace(0.005, 0.195, 20)
    q = np.where(z < 0.1, 2e-3, 5e-3)[None, :]
    assert darcy_velocity(z, q, 0.0, 0.1)[0] == pytest.approx(2e-3, rel=1e-15)
    with pytest.raises(ValueError, match="no fluid slice"):
        darcy_velocity(z, q, 0.0, 0.001)


def test_interior_gradient_is_the_bulk_slope_when_the_loose_ends_carry_less_head():
    """A bed whose end zones (one diameter each) carry half the bulk gradient: the interior slope is the
    bulk one exactly (a least-squares line through a linear profile), the manometers across the whole
    bed read less, by the share of height the ends take: i_bed = i (L - d) / L."""
    dx, d = 0.001, 0.01
    z = (np.arange(120) + 0.5) * dx
    z_b, z_t, i = 0.003, 0.063, 0.8
    lo, hi = z_b + d, z_t - d
    # head loss per height: i in the interior, i / 2 in the ends (continuous, piecewise linear p)
    slope = np.where((z > lo) & (z < hi), i, 0.5 * i) * ((z > z_b) & (z < z_t))
    p = RHO_F * G * (np.cumsum(slope[::-1])[::-1] * dx)
    got = interior_gradient(z, p[None, :], [lo + dx], [hi - dx], RHO_F, G, fallback=[-1.0])[0]
    assert got == pytest.approx(i, rel=1e-9)
    bed = measured_gradient(z, p, z_b, z_t, RHO_F, G)[0]
    expected = i * ((z_t - z_b) - d) / (z_t - z_b)
    assert bed == pytest.approx(expected, rel=dx / d)


def test_interior_gradient_falls_back_on_a_thin_or_empty_interior():
    """Fewer than MIN_INTERIOR_SLICES slice centres inside (a bed ~2 diameters deep), or an inverted
    interval (a dispersed bed thinner than 2 d): the caller's fallback, never an error or a NaN."""
    z = (np.arange(40) + 0.5) * 0.002
    p = np.stack([50.0 - 0.3 * RHO_F * G * z] * 3)
    lo = np.array([0.031, 0.05, 0.02])
    hi = np.array([0.031 + (MIN_INTERIOR_SLICES - 1) * 0.002 - 1e-9, 0.04, 0.07])  # 2, 0, 25 centres
    got = interior_gradient(z, p, lo, hi, RHO_F, G, fallback=[0.11, 0.22, 0.33])
    assert got[:2].tolist() == [0.11, 0.22]
    assert got[2] == pytest.approx(0.3, rel=1e-12)


def test_permeability_is_darcys_law_and_refuses_no_flow():
    """k = nu q / (g i): a bed of k = 1e-9 m2 under i = 0.5 with nu = 1e-6 m2/s carries
    q = k g i / nu = 4.905e-3 m/s."""
    q = 1e-9 * G * 0.5 / 1e-6
    assert permeability(q, 0.5, 1e-6, G) == pytest.approx(1e-9, rel=1e-12)
    with pytest.raises(ValueError, match="drives no flow"):
        permeability([q, q], [0.5, 0.0], 1e-6, G)
