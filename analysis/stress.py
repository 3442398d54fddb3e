"""Layer-averaged stress from contact forces (Love–Weber), the effective stress of the sand-boiling study.

**Layers.** The initial specimen, from the bed bottom to the initial bed surface (:mod:`analysis.bed`), is
cut into ``n_layers`` equal horizontal layers, numbered 1 = top ... n = bottom. Each particle belongs to
the layer holding its centre **at the first output time**; membership is fixed for the whole run, so a
layer is a material set of grains that the seepage may lift. At time ``t`` layer ``k`` is the slab
``[bottom_k + s_k(t), top_k + s_k(t)]``, ``s_k(t)`` = mean vertical displacement of its member grains
(zero for a bed at rest; the slab follows a lifted plug).

**Stress: Love–Weber with a slab weight.** Per layer and time

    sigma_ab = -(1 / V_layer) sum_c sum_{p = i, j} w_k(p, c) (x_c - x_p)_a f_{c,b}^{(p)}

(Love 1927; Weber 1966; Christoffersen, Mehrabadi & Nemat-Nasser 1981), compression positive,
``V_layer`` = layer thickness x box cross-section, ``f^{(p)}`` the contact force on ``p`` (``f`` on ``i``,
``-f`` on ``j``; a wall contact counts for ``i`` only), branches by minimum image on periodic axes. The
weight ``w_k(p, c)`` is the fraction of the branch segment ``x_p -> x_c`` (its z extent) inside the
slab: this is the coarse-grained stress with a slab (Heaviside) kernel of Goldhirsch (2010, Granular
Matter 12:239) and Weinhart et al. (2012, Granular Matter 14:289), the exact discrete form of
``(1 / h) int_slab sigma_zz(z) dz`` with ``sigma_zz(z) A`` = the force carried by the branches crossing
the plane ``z``. A slab that holds every grain gives the plain Love–Weber sum over all particles.

Why not the plain sum over the particles whose centres lie in the layer (kept as
``love_weber_zz_by_centre``): it integrates each member grain's stress over the grain's whole extent,
which reaches half a diameter beyond the slab, but divides by the slab volume. Where a layer is about
one grain thick (the default sweep's bed is 5.4 grains deep) and the packing is layered near the floor,
the number of centres in a slab is not its volume share: in the default packing layer 4 holds 37
centres against 25–30 in the others, and at i = 0 (no fluid force, an exactly known static state) the
centre sum reads 1.20 x Terzaghi (the weight above, exact) while the slab weight reads 1.00 (README,
"What the default sweep shows"). For layers many grains thick the two agree.

**Terzaghi on the actual specimen** (Terzaghi's principle ``sigma' = sigma_v - u``), per layer and time,
as slab means like the stress: ``buoyant_weight_above`` = ``(rho_s - rho_f) g`` x (solid volume above
``z``, exact spherical caps) / area; ``excess_pore_pressure`` = ``u(z) - u(z_s)``, the measured
slice-mean excess pressure relative to the top of the highest grain ``z_s`` (piezometers in the bed);
``terzaghi_stress_zz`` = their difference. With a uniform porosity and gradient i this is Terzaghi's
line ``(i_c - i) gamma_w z``; in the real 5-grain bed the loose surface zone (one diameter where the
solid fraction falls from the bulk value to zero) is far more permeable and carries little of the head
loss, so the pore pressure is not linear in depth and the top layers carry more than the line.
``seepage_force_above`` = slab mean of the z-sum of the DEM's ``hydrodynamic_force`` on the grains whose
centres lie above ``z``, per area: the solver check that the seepage force equals the pore-pressure drop.

The tensor is stored symmetrised, components ``xx yy zz xy xz yz``.

CLI: ``python -m analysis.stress RUN.nc --layers 5 --out STRESS.nc``.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np
import xarray as xr

from analysis.bed import bed_geometry_series
from analysis.gradient import darcy_velocity, interior_gradient, interpolate_profile, measured_gradient

COMPONENTS = ("xx", "yy", "zz", "xy", "xz", "yz")
_COMPONENT_INDEX = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
RUN_VARIABLES = ("time", "position", "radius", "particle_density", "z_slice", "fluid_pressure",
                 "superficial_velocity", "hydrodynamic_force", "contact_count", "contact_i", "contact_j",
                 "contact_point", "contact_force")


# CF attributes of the per-time flag of a bed that has boiled apart (analysis/bed.py); collect reuses them
BED_DISPERSED_ATTRS = {
    "long_name": "the grains no longer form a bed: height and porosity are the extent of the solid "
                 "(analysis/bed.py)",
    "flag_values": np.array([0, 1], np.int8), "flag_meanings": "bed dispersed", "units": "1",
}

# the DEM lid: the top wall (face z+) of the particle box; a wall contact of the run file has j = -1 - face
LID_FACE = 5


# ----------------------------------------------------------------------------------------------------
# geometry helpers
# ----------------------------------------------------------------------------------------------------

def minimum_image(d: np.ndarray, box_lo, box_hi, periodic) -> np.ndarray:
    """Wrap difference vectors ``d (..., 3)`` to the nearest periodic image on periodic axes."""
    d = np.array(d, dtype=float, copy=True)
    length = np.asarray(box_hi, dtype=float) - np.asarray(box_lo, dtype=float)
    for a in range(3):
        if periodic[a]:
            d[..., a] -= length[a] * np.round(d[..., a] / length[a])
    return d


# a contact at |F_t| >= SLIDING_MARGIN * mu F_n counts as sliding (the DEM caps |F_t| at mu F_n exactly;
# the margin absorbs the rotation of the normal between the force evaluation and the output positions)
SLIDING_MARGIN = 0.98


def contact_network(position, layer, n_layers, ci, cj, cforce, box_lo, box_hi, periodic, friction=None):
    """Per layer: the coordination number (grain-grain contacts per grain; each contact counts for both
    its grains, wall contacts not at all) and, given the grain-grain friction coefficient, the fraction of
    the contact ends in the layer whose contact slides (``|F_t| >= 0.98 mu F_n``, the Coulomb cap of
    solver/dem/contact_law.py). Normal ``n = (x_i - x_j) / |x_i - x_j|`` (minimum image); the run file's
    force is on i from j, so ``F_n = F . n`` (> 0: repulsive) and ``F_t = F - F_n n``.

    Returns (coordination (n_layers,), sliding fraction (n_layers,) or None); a layer whose grains have
    no contact has sliding fraction 0."""
    members = np.bincount(layer, minlength=n_layers).astype(float)
    pp = cj >= 0
    i, j, f = ci[pp], cj[pp], cforce[pp]
    ends = np.concatenate([layer[i], layer[j]])
    count = np.bincount(ends, minlength=n_layers).astype(float)
    coordination = count / np.maximum(members, 1.0)
    if friction is None:
        return coordination, None
    d = minimum_image(position[i] - position[j], box_lo, box_hi, periodic)
    n = d / np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
    fn = np.einsum("ij,ij->i", f, n)
    ft = np.linalg.norm(f - fn[:, None] * n, axis=1)
    sliding = (fn > 0) & (ft >= SLIDING_MARGIN * friction * fn)
    slid = np.bincount(ends, weights=np.concatenate([sliding, sliding]).astype(float), minlength=n_layers)
    return coordination, np.where(count > 0, slid / np.maximum(count, 1.0), 0.0)


def run_friction(run: xr.Dataset) -> float | None:
    """The grain-grain friction coefficient of the run's scene (its config_json), or None."""
    try:
        return float(json.loads(str(run.attrs["config_json"]))["contact"]["particle_particle"]["friction"])
    except (KeyError, TypeError, ValueError):
        return None


def assign_layers(z_initial: np.ndarray, z_bottom: float, z_top: float, n_layers: int):
    """Layer index (0 = top) of each particle from its initial centre height, and the layer bounds.

    Layer ``k`` (0-based) spans ``[z_top - (k+1) h, z_top - k h]`` with ``h = (z_top - z_bottom)/n``.
    Centres above the surface (a loose grain) join the top layer, below the bottom the bottom layer.
    Returns ``(layer (N,) int, layer_top (n,), layer_bottom (n,))``.
    """
    if not isinstance(n_layers, int | np.integer) or n_layers < 1:
        raise ValueError(f"n_layers = {n_layers!r} must be a positive integer (the study uses 5)")
    h = (z_top - z_bottom) / n_layers
    layer = np.clip(np.floor((z_top - np.asarray(z_initial, dtype=float)) / h), 0, n_layers - 1).astype(int)
    k = np.arange(n_layers)
    layer_top, layer_bottom = z_top - k * h, z_top - (k + 1) * h
    counts = np.bincount(layer, minlength=n_layers)
    if np.any(counts == 0):
        empty = [int(i) + 1 for i in np.nonzero(counts == 0)[0]]
        raise ValueError(
            f"layer(s) {empty} (1 = top) of {n_layers} hold no particle centre: the bed of height "
            f"{z_top - z_bottom:.6g} m is too thin for {n_layers} layers; use fewer layers or a deeper bed"
        )
    return layer, layer_top, layer_bottom


# ----------------------------------------------------------------------------------------------------
# Love–Weber sum: readable reference and vectorised version (tested equal to round-off)
# ----------------------------------------------------------------------------------------------------
def layer_stress_reference(
    position, layer, n_layers, volume, ci, cj, cpoint, cforce, box_lo, box_hi, periodic
):
    """Readable loop over contacts: the definition. Returns ``(n_layers, 3, 3)`` [Pa], compression +."""
    s = np.zeros((n_layers, 3, 3))
    for c in range(len(ci)):
        f = cforce[c]
        b = minimum_image(cpoint[c] - position[ci[c]], box_lo, box_hi, periodic)
        s[layer[ci[c]]] -= np.outer(b, f)
        if cj[c] >= 0:
            b = minimum_image(cpoint[c] - position[cj[c]], box_lo, box_hi, periodic)
            s[layer[cj[c]]] -= np.outer(b, -f)
    return s / volume


def _branches(position, ci, cj, cpoint, cforce, box_lo, box_hi, periodic):
    """Branch vectors of every contact (minimum image): ``bi`` from particle i, and for particle pairs
    (``pair = cj >= 0``; a wall contact counts for i only) ``bj`` from j, which feels ``fj = -f``."""
    ci = np.asarray(ci)
    cj = np.asarray(cj)
    cforce = np.asarray(cforce, dtype=float)
    cpoint = np.asarray(cpoint, dtype=float)
    bi = minimum_image(cpoint - position[ci], box_lo, box_hi, periodic)
    pair = cj >= 0
    bj = minimum_image(cpoint[pair] - position[cj[pair]], box_lo, box_hi, periodic)
    return ci, cj, pair, bi, bj, cforce, -cforce[pair]


def layer_stress(position, layer, n_layers, volume, ci, cj, cpoint, cforce, box_lo, box_hi, periodic):
    """Vectorised :func:`layer_stress_reference` (one ``bincount`` per tensor component)."""
    ci, cj, pair, bi, bj, cforce, fj = _branches(position, ci, cj, cpoint, cforce, box_lo, box_hi, periodic)
    li, lj = layer[ci], layer[cj[pair]]
    s = np.empty((n_layers, 3, 3))
    for a in range(3):
        for b in range(3):
            s[:, a, b] = -(
                np.bincount(li, weights=bi[:, a] * cforce[:, b], minlength=n_layers)
                + np.bincount(lj, weights=bj[:, a] * fj[:, b], minlength=n_layers)
            )
    return s / volume


def slab_fraction(z_a, z_b, lo: float, hi: float) -> np.ndarray:
    """Fraction of each segment ``[z_a, z_b]`` (its z extent) inside the slab ``[lo, hi)``.

    A horizontal segment (zero z extent) counts wholly where its height lies in ``[lo, hi)``, so
    adjacent slabs share every segment exactly once.
    """
    z_a = np.asarray(z_a, dtype=float)
    z_b = np.asarray(z_b, dtype=float)
    a, b = np.minimum(z_a, z_b), np.maximum(z_a, z_b)
    length = b - a
    overlap = np.clip(np.minimum(hi, b) - np.maximum(lo, a), 0.0, None)
    flat = length <= 1e-12 * np.maximum(1.0, np.abs(b))
    point = ((z_a >= lo) & (z_a < hi)).astype(float)
    return np.where(flat, point, overlap / np.where(flat, 1.0, length))


def slab_stress(position, slab_lo, slab_hi, volume, ci, cj, cpoint, cforce, box_lo, box_hi, periodic):
    """Love–Weber with a slab weight (module doc): ``(n_slabs, 3, 3)`` [Pa], compression positive.

    ``slab_lo``, ``slab_hi`` (n,) heights [m]; each branch segment ``x_p -> x_c`` enters slab ``k`` with
    the fraction of its z extent inside it.
    """
    ci, cj, pair, bi, bj, cforce, fj = _branches(position, ci, cj, cpoint, cforce, box_lo, box_hi, periodic)
    zi, zj = position[ci, 2], position[cj[pair], 2]
    n = len(slab_lo)
    s = np.empty((n, 3, 3))
    for k in range(n):
        wi = slab_fraction(zi, zi + bi[:, 2], slab_lo[k], slab_hi[k])
        wj = slab_fraction(zj, zj + bj[:, 2], slab_lo[k], slab_hi[k])
        s[k] = -(np.einsum("c,ca,cb->ab", wi, bi, cforce) + np.einsum("c,ca,cb->ab", wj, bj, fj))
    return s / volume


def _cap_below_integral(h: np.ndarray, z: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``int_{-inf}^{h} V_below(h') dh'`` for spheres (centre ``z``, radius ``r``): exact.

    ``V_below`` is :func:`analysis.bed.cap_volume_below`, ``pi (r a^2 - a^3 / 3)`` with
    ``a = clip(h - (z - r), 0, 2r)``; its integral in ``a`` is ``pi (r a^3 / 3 - a^4 / 12)``, and above the
    sphere the full volume accumulates linearly.
    """
    a = np.clip(h - (z - r), 0.0, 2.0 * r)
    above = np.clip(h - (z + r), 0.0, None)
    return np.pi * (r * a**3 / 3.0 - a**4 / 12.0) + (4.0 / 3.0) * np.pi * r**3 * above


def solid_volume_above_slab_mean(lo: float, hi: float, z: np.ndarray, r: np.ndarray, weight=1.0) -> float:
    """Mean over ``h`` in ``[lo, hi]`` of the solid volume above the plane ``h`` [m^3] (exact), each
    sphere's volume times ``weight`` (scalar or per sphere, e.g. its buoyant unit weight)."""
    full = (4.0 / 3.0) * np.pi * r**3
    below = (_cap_below_integral(hi, z, r) - _cap_below_integral(lo, z, r)) / (hi - lo)
    return float((np.asarray(weight) * (full - below)).sum())


def centres_above_slab_mean(lo: float, hi: float, z: np.ndarray, values: np.ndarray) -> float:
    """Mean over ``h`` in ``[lo, hi]`` of ``sum values[p]`` over the particles with centre above ``h``."""
    return float((np.asarray(values) * np.clip((z - lo) / (hi - lo), 0.0, 1.0)).sum())


def profile_slab_mean(z_slice, values, lo: float, hi: float, samples: int = 257) -> float:
    """Mean of the linearly interpolated slice profile over ``[lo, hi]`` (trapezoid on a fine grid)."""
    z_slice = np.asarray(z_slice, dtype=float)
    values = np.asarray(values, dtype=float)
    interpolate_profile(z_slice, values, lo)  # refuses a slab off the fluid slices
    interpolate_profile(z_slice, values, hi)
    zq = np.linspace(lo, hi, samples)
    v = np.interp(zq, z_slice, values)
    # linear extrapolation beyond the end slices, as interpolate_profile does
    below, above = zq < z_slice[0], zq > z_slice[-1]
    slope_lo = (values[1] - values[0]) / (z_slice[1] - z_slice[0])
    slope_hi = (values[-1] - values[-2]) / (z_slice[-1] - z_slice[-2])
    v[below] = values[0] + (zq[below] - z_slice[0]) * slope_lo
    v[above] = values[-1] + (zq[above] - z_slice[-1]) * slope_hi
    return float(np.trapezoid(v, zq) / (hi - lo))


def contact_offsets(contact_count: np.ndarray, n_contact: int) -> np.ndarray:
    """Start offsets (T+1,) of each time's contacts in the CF contiguous ragged array."""
    count = np.asarray(contact_count, dtype=np.int64)
    if np.any(count < 0):
        raise ValueError("contact_count holds negative values: not a CF contiguous ragged array")
    offsets = np.concatenate([[0], np.cumsum(count)])
    if offsets[-1] != n_contact:
        raise ValueError(
            f"contact_count sums to {offsets[-1]} but the contact dimension has {n_contact} entries: "
            "the run file's ragged contact array is inconsistent"
        )
    return offsets


# ----------------------------------------------------------------------------------------------------
# the whole run
# ----------------------------------------------------------------------------------------------------
def _attr3(ds: xr.Dataset, name: str) -> np.ndarray:
    if name not in ds.attrs:
        raise ValueError(f"run file lacks the global attribute {name!r} (docs/architecture.md, 'Run file')")
    value = np.atleast_1d(np.asarray(ds.attrs[name], dtype=float))
    if value.shape != (3,):
        raise ValueError(f"run attribute {name!r} must hold 3 values; got {value!r}")
    return value


def _attr1(ds: xr.Dataset, name: str) -> float:
    if name not in ds.attrs:
        raise ValueError(f"run file lacks the global attribute {name!r} (docs/architecture.md, 'Run file')")
    return float(np.asarray(ds.attrs[name]).reshape(-1)[0])


def gravity_magnitude(gravity: np.ndarray) -> float:
    """|g| for gravity along -z; refuse any other direction (layers are horizontal)."""
    g = -float(gravity[2])
    if g <= 0 or np.hypot(gravity[0], gravity[1]) > 1e-9 * abs(g):
        raise ValueError(
            f"gravity = {list(gravity)} m s-2 must point along -z for horizontal layers and a bed height"
        )
    return g


def analyse_run(run: xr.Dataset, n_layers: int = 5) -> xr.Dataset:
    """Stress file dataset for one run dataset: layer stresses, bed height, porosity, gradient, Darcy."""
    box_lo, box_hi = _attr3(run, "box_lo"), _attr3(run, "box_hi")
    periodic = tuple(bool(p) for p in _attr3(run, "periodic"))
    gravity = gravity_magnitude(_attr3(run, "gravity"))
    rho_f, viscosity = _attr1(run, "fluid_density"), _attr1(run, "fluid_viscosity")
    missing = [v for v in RUN_VARIABLES if v not in run.variables]
    if missing:
        raise ValueError(f"run file lacks the variable(s) {missing} (docs/architecture.md, 'Run file')")

    time = np.asarray(run["time"].values, dtype=float)
    position = np.asarray(run["position"].values, dtype=float)
    radius = np.asarray(run["radius"].values, dtype=float)
    rho_s = np.asarray(run["particle_density"].values, dtype=float)
    if position.shape != (time.size, radius.size, 3):
        raise ValueError(f"position has shape {position.shape}, expected (time, particle, axis) = "
                         f"({time.size}, {radius.size}, 3)")

    bed = bed_geometry_series(position, radius, box_lo, box_hi, periodic, times=time)
    layer, layer_top, layer_bottom = assign_layers(position[0, :, 2], bed["z_bottom"][0], bed["z_top"][0],
                                                   n_layers)
    area = float((box_hi[0] - box_lo[0]) * (box_hi[1] - box_lo[1]))
    thickness = (bed["z_top"][0] - bed["z_bottom"][0]) / n_layers
    volume = thickness * area

    ci = np.asarray(run["contact_i"].values, dtype=np.int64)
    cj = np.asarray(run["contact_j"].values, dtype=np.int64)
    cpoint = np.asarray(run["contact_point"].values, dtype=float)
    cforce = np.asarray(run["contact_force"].values, dtype=float)
    offsets = contact_offsets(run["contact_count"].values, ci.size)
    if ci.size and (ci.min() < 0 or ci.max() >= radius.size or cj.max() >= radius.size):
        raise ValueError("contact_i/contact_j hold particle indices outside [0, N): corrupt run file")

    hydro_z = np.asarray(run["hydrodynamic_force"].values, dtype=float)[..., 2]
    if hydro_z.shape != (time.size, radius.size):
        raise ValueError(f"hydrodynamic_force has shape {run['hydrodynamic_force'].shape}, expected "
                         f"(time, particle, axis) = ({time.size}, {radius.size}, 3)")
    z_slice = np.asarray(run["z_slice"].values, dtype=float)
    pressure = np.asarray(run["fluid_pressure"].values, dtype=float)
    volumes = 4.0 / 3.0 * np.pi * radius**3
    buoyant_unit = (rho_s - rho_f) * gravity  # per grain [N m-3]

    counts = np.bincount(layer, minlength=n_layers)
    sigma = np.empty((n_layers, time.size, len(COMPONENTS)))
    by_centre = np.empty((n_layers, time.size))
    shift = np.empty((n_layers, time.size))
    weight_above = np.empty((n_layers, time.size))
    pore = np.empty((n_layers, time.size))
    seepage_above = np.empty((n_layers, time.size))
    lid_pressure = np.empty(time.size)
    friction = run_friction(run)
    coordination = np.empty((n_layers, time.size))
    sliding = np.empty((n_layers, time.size)) if friction is not None else None
    for t in range(time.size):
        z_t = position[t, :, 2]
        shift[:, t] = np.bincount(layer, weights=z_t - position[0, :, 2], minlength=n_layers) / counts
        lo, hi = layer_bottom + shift[:, t], layer_top + shift[:, t]
        sl = slice(offsets[t], offsets[t + 1])
        args = (ci[sl], cj[sl], cpoint[sl], cforce[sl], box_lo, box_hi, periodic)
        # the lid's push on the grains: minus the z force on every grain from the z+ wall, per area
        lid_pressure[t] = -float(cforce[sl][cj[sl] == -1 - LID_FACE, 2].sum()) / area + 0.0
        z_net, slide = contact_network(position[t], layer, n_layers, ci[sl], cj[sl], cforce[sl], box_lo,
                                       box_hi, periodic, friction)
        coordination[:, t] = z_net
        if sliding is not None:
            sliding[:, t] = slide
        s = slab_stress(position[t], lo, hi, volume, *args)
        s = 0.5 * (s + s.transpose(0, 2, 1))
        for k, (a, b) in enumerate(_COMPONENT_INDEX):
            sigma[:, t, k] = s[:, a, b]
        by_centre[:, t] = layer_stress(position[t], layer, n_layers, volume, *args)[:, 2, 2]
        z_solid_top = float((z_t + radius).max())
        u_top = interpolate_profile(z_slice, pressure[t], z_solid_top)
        for k in range(n_layers):
            weight_above[k, t] = solid_volume_above_slab_mean(lo[k], hi[k], z_t, radius, buoyant_unit) / area
            pore[k, t] = profile_slab_mean(z_slice, pressure[t], lo[k], hi[k]) - u_top
            seepage_above[k, t] = centres_above_slab_mean(lo[k], hi[k], z_t, hydro_z[t]) / area

    grad = measured_gradient(z_slice, pressure, bed["z_bottom"], bed["z_top"], rho_f, gravity)
    darcy = darcy_velocity(z_slice, run["superficial_velocity"].values, bed["z_bottom"], bed["z_top"])
    d_mean = 2.0 * float(radius.mean())  # the interior: the slab of the bulk porosity (analysis/bed.py)
    grad_in = interior_gradient(z_slice, pressure, bed["z_bottom"] + d_mean, bed["z_top"] - d_mean, rho_f,
                                gravity, fallback=grad)

    sigma += 0.0  # no negative zeros in the file
    uniform = bool(np.all(rho_s == rho_s[0]))
    rho_s_mean = float(rho_s[0]) if uniform else float((rho_s * volumes).sum() / volumes.sum())
    z_top0 = bed["z_top"][0]
    layers = np.arange(1, n_layers + 1)

    def var(dims, data, units, long_name, **extra):
        return xr.Variable(dims, data, {"units": units, "long_name": long_name, **extra})

    ds = xr.Dataset(
        {
            "effective_stress_zz": var(("layer", "time"), sigma[:, :, 2], "Pa",
                                       "vertical effective stress (Love-Weber sigma_zz with a slab weight, "
                                       "compression positive)"),
            "stress": var(("layer", "time", "component"), sigma, "Pa",
                          "layer-averaged Love-Weber stress tensor from contact forces (slab weight), "
                          "symmetrised, compression positive"),
            "love_weber_zz_by_centre": var(("layer", "time"), by_centre + 0.0, "Pa",
                                           "Love-Weber sigma_zz summed over the grains with centres in the "
                                           "layer, over the layer volume (for comparison)"),
            "terzaghi_stress_zz": var(("layer", "time"), weight_above - pore + 0.0, "Pa",
                                      "Terzaghi effective stress of the actual specimen: buoyant weight of "
                                      "solid above minus excess pore pressure, layer mean"),
            "buoyant_weight_above": var(("layer", "time"), weight_above, "Pa",
                                        "buoyant weight of the solid above, per area, layer mean"),
            "excess_pore_pressure": var(("layer", "time"), pore + 0.0, "Pa",
                                        "excess pore pressure relative to the top of the highest grain, "
                                        "layer mean"),
            "seepage_force_above": var(("layer", "time"), seepage_above + 0.0, "Pa",
                                       "vertical hydrodynamic force on the grains with centres above, per "
                                       "area, layer mean"),
            "coordination_number": var(("layer", "time"), coordination, "1",
                                       "grain-grain contacts per grain of the layer (each contact counts for "
                                       "both its grains; wall contacts not counted)"),
            **({"sliding_fraction": var(("layer", "time"), sliding, "1",
                                        "fraction of the layer's grain-grain contact ends at the Coulomb "
                                        "limit (|F_t| >= 0.98 mu F_n)")} if sliding is not None else {}),
            "layer_displacement": var(("layer", "time"), shift, "m",
                                      "mean vertical displacement of the layer's grains (the slab follows)"),
            "layer_depth": var(("layer",), z_top0 - 0.5 * (layer_top + layer_bottom), "m",
                               "depth of the layer centre below the initial bed surface"),
            "layer_top": var(("layer",), layer_top, "m", "height of the layer top (initial specimen)"),
            "layer_bottom": var(("layer",), layer_bottom, "m",
                                "height of the layer bottom (initial specimen)"),
            "layer_particle_count": var(("layer",), np.bincount(layer, minlength=n_layers).astype(np.int32),
                                        "1", "number of particles assigned to the layer at the first time"),
            "bed_height": var(("time",), bed["height"], "m", "bed height (surface minus bottom)"),
            "bed_top": var(("time",), bed["z_top"], "m", "height of the bed surface"),
            "bed_bottom": var(("time",), bed["z_bottom"], "m", "height of the bed bottom"),
            "porosity": var(("time",), bed["porosity"], "1", "bulk porosity of the bed interior"),
            "bed_dispersed": xr.Variable(("time",), bed["dispersed"].astype(np.int8),
                                         dict(BED_DISPERSED_ATTRS)),
            "lid_pressure": var(("time",), lid_pressure, "Pa",
                                "downward force of the DEM lid (top wall of the particle box) on the "
                                "grains per cross-section area; > 0: grains press on the lid, the "
                                "column's headroom is spent"),
            "measured_gradient": var(("time",), grad, "1",
                                     "hydraulic gradient across the bed from excess pressure at its bottom "
                                     "and surface"),
            "darcy_velocity": var(("time",), darcy, "m s-1",
                                  "superficial (Darcy) velocity averaged over the slices inside the bed"),
            "interior_gradient": var(("time",), grad_in, "1",
                                     "hydraulic gradient in the bed interior (one diameter off each end): "
                                     "least-squares slope of the excess pressure (across the whole bed "
                                     "where the interior holds fewer than 3 slices)"),
        },
        coords={
            "layer": ("layer", layers, {"units": "1", "long_name": "layer number (1 = top)"}),
            "time": ("time", time, {"units": "s", "long_name": "simulated time"}),
            "component": ("component", np.array(COMPONENTS),
                          {"long_name": "stress tensor component"}),
        },
    )
    ds.attrs.update(
        n_layers=n_layers,
        layer_assignment=("particle centre height at the first output time; membership fixed; the layer "
                          "slab moves with its grains' mean vertical displacement"),
        stress_estimator=("Love-Weber with a slab weight: each branch segment counts with the fraction of "
                          "its z extent inside the layer slab (Goldhirsch 2010; analysis/stress.py)"),
        terzaghi_definition=("sigma' = buoyant weight of solid above z per area (exact caps) - excess pore "
                             "pressure u(z) - u(top of highest grain), both layer means"),
        bed_definition=("bed surface/bottom: highest/lowest height where the solid fraction of a "
                        "one-diameter slab is half the bulk value (analysis/bed.py)"),
        porosity_definition=("1 - solid fraction between one diameter above the bed bottom and one below "
                             "the surface, one diameter from non-periodic side walls (analysis/bed.py)"),
        particle_density=rho_s_mean,
        fluid_density=rho_f,
        fluid_viscosity=viscosity,
        gravity=gravity,
        box_lo=box_lo,
        box_hi=box_hi,
        periodic=np.array(periodic, dtype=np.int32),
        mean_diameter=d_mean,
        run_config_sha256=str(run.attrs.get("config_sha256", "")),
        run_code_version=str(run.attrs.get("code_version", "")),
        run_config_json=str(run.attrs.get("config_json", "")),
        run_numerics_json=str(run.attrs.get("numerics_json", "")),
        run_warnings=str(run.attrs.get("run_warnings", "[]")),
    )
    return ds


def open_run(path: str | os.PathLike) -> xr.Dataset:
    """Open a run file without CF time decoding (time stays seconds as floats); ValueError if it is not
    netCDF at all."""
    from solver.io.netcdf import require_netcdf

    require_netcdf(path, "netCDF run file (python -m solver run writes one)")
    return xr.open_dataset(path, decode_times=False, decode_timedelta=False)


def write_stress(run_path: str | os.PathLike, out_path: str | os.PathLike, n_layers: int = 5) -> Path:
    from solver.io.netcdf import write_netcdf_atomic

    with open_run(run_path) as run:
        ds = analyse_run(run, n_layers)
    config = {
        "analysis": "stress",
        "n_layers": n_layers,
        "run_file": Path(run_path).name,
        "run_config_sha256": ds.attrs["run_config_sha256"],
    }
    return write_netcdf_atomic(ds, out_path, config=config)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m analysis.stress", description=__doc__.splitlines()[0])
    parser.add_argument("run", help="run netCDF written by `python -m solver run`")
    parser.add_argument("--layers", type=int, default=5, help="number of equal horizontal layers (default 5)")
    parser.add_argument("--out", required=True, help="stress netCDF to write")
    args = parser.parse_args(argv)
    if not Path(args.run).is_file():
        parser.error(f"run file {args.run!r} does not exist: run `python -m solver run` (or the sweep) first")
    if args.layers < 1:
        parser.error(f"--layers {args.layers}: needs at least 1 layer (the study uses 5)")
    from solver.io.outputs import output_problem

    if (problem := output_problem(args.out, example="stress.nc")) is not None:
        parser.error(f"--out {problem}")
    try:
        path = write_stress(args.run, args.out, args.layers)
    except (ValueError, KeyError) as exc:  # a run the analysis cannot read: say which and why
        parser.exit(2, f"{parser.prog}: error: {args.run}: {exc}\n")
    with xr.open_dataset(path, decode_times=False) as ds:
        summary = {
            "out": str(path),
            "layers": int(ds.sizes["layer"]),
            "times": int(ds.sizes["time"]),
            "bed_height_m": [float(ds.bed_height[0]), float(ds.bed_height[-1])],
            "porosity_initial": float(ds.porosity[0]),
        }
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
