"""Hydraulic gradient across the bed and Darcy velocity, from the run file's slice profiles.

The fluid carries only the **excess** (non-hydrostatic) pressure (docs/architecture.md, "Buoyancy"),
so the head loss across the bed is the excess-pressure difference directly. As manometers at the bed
bottom ``z_b`` and surface ``z_t`` would read it:

    i = (p(z_b) - p(z_t)) / (rho_f g (z_t - z_b))

with ``p`` the slice-mean excess pressure ``fluid_pressure(time, z_slice)`` interpolated linearly
between slice centres (and extrapolated linearly from the two end slices by at most one slice spacing,
e.g. a bed resting on the bottom face lies half a cell below the first slice centre).

The Darcy velocity is the superficial velocity ``(1/A) sum (1 - phi) u_z dx^2`` averaged over the slices
whose centres lie inside the bed, ``z_b <= z_slice <= z_t``; by continuity of an incompressible flow it
is uniform in z at steady state, so the average only reduces noise.

**Interior gradient and permeability.** A bed a few grains deep has loose zones at its ends (the solid
fraction falls from the bulk value to zero over about a diameter at the surface, and the packing is
looser against the bottom plate) that carry less of the head loss per height than the bulk. The
**interior gradient** is the least-squares slope of the excess-pressure profile over the slices whose
centres lie in the bed interior ``[z_b + d, z_t - d]`` -- the slab that defines the bulk porosity
(analysis/bed.py) -- so that Darcy's law in the bulk, ``k = nu q / (g i_interior)`` (:func:`permeability`,
with the *simulated* kinematic viscosity nu), compares with Kozeny-Carman at the bulk porosity on the
same slab. ``k`` from the manometer gradient ``i`` across the whole bed is the bed's effective
permeability, loose ends included; it is not comparable with Kozeny-Carman at the bulk porosity.
"""

from __future__ import annotations

import numpy as np


def _check_slices(z_slice: np.ndarray) -> np.ndarray:
    z_slice = np.asarray(z_slice, dtype=float)
    if z_slice.ndim != 1 or z_slice.size < 2 or np.any(np.diff(z_slice) <= 0):
        raise ValueError(
            f"z_slice must be a strictly increasing 1-D array of at least 2 heights; got shape "
            f"{z_slice.shape}"
        )
    return z_slice


def interpolate_profile(z_slice: np.ndarray, values: np.ndarray, zq: float) -> float:
    """Linear interpolation of a slice profile at height ``zq``; linear extrapolation from the end
    slices by at most one slice spacing, a clear error beyond."""
    z_slice = _check_slices(z_slice)
    values = np.asarray(values, dtype=float)
    lo_limit = z_slice[0] - (z_slice[1] - z_slice[0])
    hi_limit = z_slice[-1] + (z_slice[-1] - z_slice[-2])
    if not lo_limit <= zq <= hi_limit:
        raise ValueError(
            f"height {zq:.6g} m lies outside the fluid slices [{z_slice[0]:.6g}, {z_slice[-1]:.6g}] m by "
            "more than one slice spacing; the bed must lie inside the fluid domain"
        )
    k = int(np.clip(np.searchsorted(z_slice, zq) - 1, 0, z_slice.size - 2))
    w = (zq - z_slice[k]) / (z_slice[k + 1] - z_slice[k])
    return float((1.0 - w) * values[k] + w * values[k + 1])


def _profile_args(pressure, z_lo, z_hi, fluid_density: float, gravity: float):
    """(T, S) pressure and the (T,) heights of a gradient, with positive density and gravity checked."""
    pressure = np.atleast_2d(np.asarray(pressure, dtype=float))
    z_lo = np.broadcast_to(np.asarray(z_lo, dtype=float), (pressure.shape[0],))
    z_hi = np.broadcast_to(np.asarray(z_hi, dtype=float), (pressure.shape[0],))
    if fluid_density <= 0 or gravity <= 0:
        raise ValueError(
            f"fluid_density ({fluid_density}) and gravity ({gravity}) must be positive for a gradient"
        )
    return pressure, z_lo, z_hi


def measured_gradient(
    z_slice: np.ndarray, pressure: np.ndarray, z_bottom, z_top, fluid_density: float, gravity: float
) -> np.ndarray:
    """Hydraulic gradient across the bed, ``(p(z_b) - p(z_t)) / (rho_f g (z_t - z_b))``, per time.

    ``pressure (T, S)`` excess pressure [Pa] on ``z_slice (S,)`` [m]; ``z_bottom``, ``z_top`` (T,) [m];
    ``fluid_density`` [kg m-3]; ``gravity`` = |g| [m s-2]. Returns ``(T,)`` [1].
    """
    pressure, z_bottom, z_top = _profile_args(pressure, z_bottom, z_top, fluid_density, gravity)
    out = np.empty(pressure.shape[0])
    for t in range(pressure.shape[0]):
        if z_top[t] <= z_bottom[t]:
            raise ValueError(f"bed top {z_top[t]:.6g} m not above bed bottom {z_bottom[t]:.6g} m at time {t}")
        pb = interpolate_profile(z_slice, pressure[t], z_bottom[t])
        pt = interpolate_profile(z_slice, pressure[t], z_top[t])
        out[t] = (pb - pt) / (fluid_density * gravity * (z_top[t] - z_bottom[t]))
    return out


def darcy_velocity(z_slice: np.ndarray, superficial_velocity: np.ndarray, z_bottom, z_top) -> np.ndarray:
    """Superficial (Darcy) velocity averaged over the slices inside the bed, per time [m s-1]."""
    z_slice = _check_slices(z_slice)
    q = np.atleast_2d(np.asarray(superficial_velocity, dtype=float))
    z_bottom = np.broadcast_to(np.asarray(z_bottom, dtype=float), (q.shape[0],))
    z_top = np.broadcast_to(np.asarray(z_top, dtype=float), (q.shape[0],))
    out = np.empty(q.shape[0])
    for t in range(q.shape[0]):
        inside = (z_slice >= z_bottom[t]) & (z_slice <= z_top[t])
        if not inside.any():
            raise ValueError(
                f"no fluid slice centre lies inside the bed [{z_bottom[t]:.6g}, {z_top[t]:.6g}] m at time "
                f"index {t}; the lattice is too coarse for this bed"
            )
        out[t] = q[t, inside].mean()
    return out


MIN_INTERIOR_SLICES = 3  # fewest slice centres the interior slope is fitted through


def interior_gradient(
    z_slice: np.ndarray, pressure: np.ndarray, z_lo, z_hi, fluid_density: float, gravity: float, fallback
) -> np.ndarray:
    """Hydraulic gradient in the bed interior: ``-(dp/dz) / (rho_f g)``, the least-squares slope of the
    excess pressure over the slices with centres in ``[z_lo, z_hi]``, per time (module docstring).

    ``pressure (T, S)`` [Pa] on ``z_slice (S,)`` [m]; ``z_lo``, ``z_hi`` (T,) [m]. A time whose interval
    holds fewer than ``MIN_INTERIOR_SLICES`` slice centres (a bed only ~2 diameters deep, or one that
    boiled apart, where ``z_hi`` may even lie below ``z_lo``) takes ``fallback`` (T,) instead -- the
    caller's manometer gradient across the whole bed (:func:`measured_gradient`) -- so the value is
    always defined. Returns ``(T,)`` [1].
    """
    z_slice = _check_slices(z_slice)
    pressure, z_lo, z_hi = _profile_args(pressure, z_lo, z_hi, fluid_density, gravity)
    fallback = np.broadcast_to(np.asarray(fallback, dtype=float), (pressure.shape[0],))
    out = np.empty(pressure.shape[0])
    for t in range(pressure.shape[0]):
        inside = (z_slice >= z_lo[t]) & (z_slice <= z_hi[t])
        if inside.sum() >= MIN_INTERIOR_SLICES:
            slope = np.polyfit(z_slice[inside], pressure[t, inside], 1)[0]
            out[t] = -slope / (fluid_density * gravity) + 0.0
        else:
            out[t] = fallback[t]
    return out


def permeability(darcy: np.ndarray, gradient: np.ndarray, viscosity: float, gravity: float) -> np.ndarray:
    """Darcy's law for the intrinsic permeability, ``k = nu q / (g i)`` [m2], from the Darcy velocity
    ``q`` [m s-1] and the hydraulic gradient ``i`` [1] driving it, with the kinematic viscosity ``nu``
    [m2 s-1] that the fluid had (the simulated one where the viscosity was scaled). Where ``|i|`` is
    below 1e-6 (no flow is driven) k is undefined: a clear error, never a NaN or inf."""
    darcy = np.asarray(darcy, dtype=float)
    gradient = np.asarray(gradient, dtype=float)
    if viscosity <= 0 or gravity <= 0:
        raise ValueError(f"viscosity ({viscosity}) and gravity ({gravity}) must be positive for a "
                         "permeability")
    if np.any(np.abs(gradient) < 1e-6):
        raise ValueError(f"hydraulic gradient {gradient.min():.3g}: |i| < 1e-6 drives no flow, the "
                         "permeability is undefined; take it from a run with i > 0")
    return viscosity * darcy / (gravity * gradient)
