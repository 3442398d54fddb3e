"""Fused collide-and-stream kernel, in place with the AA pattern (Bailey et al. 2009), Numba.

One population array ``f`` (Q, nx, ny, nz) is updated in place; steps alternate:

* even step (parity 0): read ``f_a(x)`` from slot a of cell x, collide, write ``f*_a(x)`` into
  slot ``abar`` of the same cell x (no neighbour access at all);
* odd step (parity 1): read the population arriving along ``c_a`` from slot ``abar`` of cell
  ``x - c_a``, collide, write ``f*_a`` into slot a of ``x + c_a``.

After an odd step the array is in natural layout again. Each row (x, y) reads exactly the
memory it writes, so rows run in parallel without races (slabs of x-planes on threads).

Boundary links (faces.py): the *writer* of a population that leaves the box through a wall or
pressure face applies the reflection rule and stores the result where the reader will look
for it -- slot ``abar`` of its own cell; the reader of an incoming crossing link reads slot a
of its own cell. Only the z ends of rows at a non-periodic z face and rows on a non-periodic x or
y face take the slow path (the periodic wrap of the z ends runs in the bulk kernels, codegen.py),
and on the even step not even those of a resting wall: no cell reads or writes a neighbour then,
and the resting wall's rule leaves the populations as they are. On the odd step, an axis with
resting walls on both faces runs the periodic bulk kernels too, around a swap of the slot pairs its
crossing links form (wall_swaps.py), where every x and y face is periodic or such a wall.

Collision (collision.py): BGK is TRT with omega- = omega+; Guo forcing; PSM blend
(MISSION eq. 12, psm.py) on cells with ``solid_index >= 0``. Every float literal comes from the
``prm`` array. **Precision:** the helpers compute in float64 for both population dtypes: the row
buffers, ``prm``, ``c``, ``w`` and the face values are float64, the gathers widen float32 populations
exactly and the scatters round the results to the population dtype once. So each helper compiles once
for both precisions (cold compile: see benchmarks/lbm_vs_lbmpy.md, session 15), and a float32
lattice's face cells are computed more accurately than its bulk, whose generated kernels
(codegen.py) run in float32 throughout.

``prm`` layout: see ``PRM`` below.

The buffer helpers of the general path (line gather and scatter, moments, collision, the face rules)
compile with the bulk kernels' options (``_numba_noalias.ROW_OPTIONS``): their array arguments are
distinct arrays (populations, row buffers, moments; the ones that alias are only read), so
``noalias`` is truthful, and with the numpy error model the pressure rule's divisions no longer keep
its loop scalar. On the seepage column (30 x 30 x 59, pressure faces in z, 1 thread) the z faces'
cost fell from 124-127 to 102-103 ns per end cell above the periodic step (two alternations).

Since the generated kernels (codegen.py, ``_generated/``) took over the bulk, this module is the
*general path*: its helpers handle any link kind on a row on a non-periodic x/y face (``_gather_row``
... ``_scatter_row``) and on the z ends of a plane's bulk rows at a non-periodic z face (``_gather_line``
... ``_scatter_line``), called in sequence from the generated driver (codegen._general_row,
codegen._general_line); ``aa_moments`` / ``aa_populations`` read the state.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from solver.lbm._numba_noalias import CALLEE_OPTIONS, ENTRY_OPTIONS, EXACT_OPTIONS, ROW_OPTIONS

LANES = 8  # pairs per run of the rigid-body passes (psm.body_runs pads every run to it)

PRM = ("omega_p", "omega_m", "Fx", "Fy", "Fz", "g_p", "g_m", "zero", "one", "half", "three", "p4_5", "p1_5",
       "nine", "two", "six")
(I_WP, I_WM, I_FX, I_FY, I_FZ, I_GP, I_GM, I_ZERO, I_ONE, I_HALF, I_THREE, I_P45, I_P15, I_NINE, I_TWO,
 I_SIX) = range(len(PRM))


def make_prm(tau, omega_m, body_force) -> np.ndarray:
    """The general path's constants (``PRM``), float64 for both population dtypes (module docstring)."""
    wp = 1.0 / tau
    vals = dict(omega_p=wp, omega_m=omega_m, Fx=body_force[0], Fy=body_force[1], Fz=body_force[2],
                g_p=1.0 - wp / 2.0, g_m=1.0 - omega_m / 2.0, zero=0.0, one=1.0, half=0.5, three=3.0,
                p4_5=4.5, p1_5=1.5, nine=9.0, two=2.0, six=6.0)
    return np.array([vals[k] for k in PRM], dtype=np.float64)


@njit(**CALLEE_OPTIONS)
def _link_kind(xn, yn, zn, nx, ny, nz, face_kind):
    """(kind, face) of a link to target (xn, yn, zn); see faces.link_kind (0 = inside/periodic).
    For walls ``face`` is a bit mask of all crossed wall faces (their velocities are summed)."""
    kind = 0
    face = -1
    walls = 0
    for axis in range(3):
        if axis == 0:
            p, n = xn, nx
        elif axis == 1:
            p, n = yn, ny
        else:
            p, n = zn, nz
        if p < 0:
            fc = 2 * axis
        elif p >= n:
            fc = 2 * axis + 1
        else:
            continue
        k = face_kind[fc]
        if k == 1:
            walls |= 1 << fc
        elif k == 2 and kind == 0:
            kind = 2
            face = fc
    if walls != 0:
        return 1, walls
    return kind, face


@njit(**CALLEE_OPTIONS)
def _gather_row(f, x, y, parity, ci, opp, face_kind, buf):
    """Pre-collision populations of row (x, y) into buf (Q, nz). (No array views in the hot loops:
    a view costs an atomic reference count on f, shared by all threads.)"""
    Q, nx, ny, nz = f.shape
    z_row = np.int64(0)  # a link test of the row's bulk (z inside); a variable, not a literal 0:
    # a literal argument compiles the callee once more, for Literal[int](0)
    for a in range(Q):
        if parity == 0 or a == 0:
            for z in range(nz):
                buf[a, z] = f[a, x, y, z]
            continue
        xs = x - ci[a, 0]
        ys = y - ci[a, 1]
        cz = ci[a, 2]
        k, fc = _link_kind(xs, ys, z_row, nx, ny, nz, face_kind)
        if k != 0:
            for z in range(nz):
                buf[a, z] = f[a, x, y, z]
            continue
        if xs < 0:
            xs += nx
        elif xs >= nx:
            xs -= nx
        if ys < 0:
            ys += ny
        elif ys >= ny:
            ys -= ny
        ao = opp[a]
        for z in range(1, nz - 1):
            buf[a, z] = f[ao, xs, ys, np.uintp(z - cz)]  # unsigned: no wraparound test, vectorises
        for z in (0, nz - 1):
            zs = z - cz
            if zs < 0:
                if face_kind[4] == 0:
                    buf[a, z] = f[ao, xs, ys, zs + nz]
                else:
                    buf[a, z] = f[a, x, y, z]
            elif zs >= nz:
                if face_kind[5] == 0:
                    buf[a, z] = f[ao, xs, ys, zs - nz]
                else:
                    buf[a, z] = f[a, x, y, z]
            else:
                buf[a, z] = f[ao, xs, ys, zs]


@njit(**CALLEE_OPTIONS)
def _scatter_row(f, x, y, parity, ci, opp, face_kind, out):
    """Write post-collision row (Q, nz) to its AA destinations (see module docstring)."""
    Q, nx, ny, nz = f.shape
    z_row = np.int64(0)  # a link test of the row's bulk (z inside); a variable, not a literal 0:
    # a literal argument compiles the callee once more, for Literal[int](0)
    for a in range(Q):
        ao = opp[a]
        if parity == 0 or a == 0:
            for z in range(nz):
                f[ao, x, y, z] = out[a, z]
            continue
        xd = x + ci[a, 0]
        yd = y + ci[a, 1]
        cz = ci[a, 2]
        k, fc = _link_kind(xd, yd, z_row, nx, ny, nz, face_kind)
        if k != 0:
            for z in range(nz):
                f[ao, x, y, z] = out[a, z]
            continue
        if xd < 0:
            xd += nx
        elif xd >= nx:
            xd -= nx
        if yd < 0:
            yd += ny
        elif yd >= ny:
            yd -= ny
        for z in range(1, nz - 1):
            f[a, xd, yd, np.uintp(z + cz)] = out[a, z]
        for z in (0, nz - 1):
            zd = z + cz
            if zd < 0:
                if face_kind[4] == 0:
                    f[a, xd, yd, zd + nz] = out[a, z]
                else:
                    f[ao, x, y, z] = out[a, z]
            elif zd >= nz:
                if face_kind[5] == 0:
                    f[a, xd, yd, zd - nz] = out[a, z]
                else:
                    f[ao, x, y, z] = out[a, z]
            else:
                f[a, xd, yd, zd] = out[a, z]


@njit(**ROW_OPTIONS)
def _moments_row(buf, c, prm, rho, ux, uy, uz):
    """rho (eq. 9) and Guo-shifted u = (sum f c + F/2)/rho (eq. 10) of a row."""
    Q, nz = buf.shape
    zero = prm[I_ZERO]
    b0 = buf[0]
    for z in range(nz):
        rho[z] = b0[z]
        ux[z] = zero
        uy[z] = zero
        uz[z] = zero
    for p in range(1, Q, 2):
        bi = buf[p]
        bj = buf[p + 1]
        cx = c[p, 0]
        cy = c[p, 1]
        cz = c[p, 2]
        for z in range(nz):
            s = bi[z] + bj[z]
            d = bi[z] - bj[z]
            rho[z] += s
            ux[z] += cx * d
            uy[z] += cy * d
            uz[z] += cz * d
    one = prm[I_ONE]
    half = prm[I_HALF]
    hfx = half * prm[I_FX]
    hfy = half * prm[I_FY]
    hfz = half * prm[I_FZ]
    for z in range(nz):
        inv = one / rho[z]
        ux[z] = (ux[z] + hfx) * inv
        uy[z] = (uy[z] + hfy) * inv
        uz[z] = (uz[z] + hfz) * inv


@njit(**ROW_OPTIONS)
def _collide_row(buf, out, c, w, prm, rho, ux, uy, uz, usq, uF):
    """TRT (BGK when omega- = omega+) with Guo forcing; buf -> out, pairwise (a, abar)."""
    Q, nz = buf.shape
    wp = prm[I_WP]
    wm = prm[I_WM]
    gp = prm[I_GP]
    gm = prm[I_GM]
    Fx = prm[I_FX]
    Fy = prm[I_FY]
    Fz = prm[I_FZ]
    one = prm[I_ONE]
    half = prm[I_HALF]
    three = prm[I_THREE]
    p45 = prm[I_P45]
    p15 = prm[I_P15]
    nine = prm[I_NINE]
    for z in range(nz):
        usq[z] = p15 * (ux[z] * ux[z] + uy[z] * uy[z] + uz[z] * uz[z])
        uF[z] = three * (ux[z] * Fx + uy[z] * Fy + uz[z] * Fz)
    w0 = w[0]
    b0 = buf[0]
    o0 = out[0]
    for z in range(nz):
        feq = w0 * rho[z] * (one - usq[z])
        o0[z] = b0[z] - wp * (b0[z] - feq) - gp * w0 * uF[z]
    for p in range(1, Q, 2):
        bi = buf[p]
        bj = buf[p + 1]
        oi = out[p]
        oj = out[p + 1]
        cx = c[p, 0]
        cy = c[p, 1]
        cz = c[p, 2]
        wa = w[p]
        cF = cx * Fx + cy * Fy + cz * Fz
        s_odd = gm * wa * three * cF
        gw9cF = gp * wa * nine * cF
        gw = gp * wa
        for z in range(nz):
            eu = cx * ux[z] + cy * uy[z] + cz * uz[z]
            wr = wa * rho[z]
            eq_p = wr * (one + p45 * eu * eu - usq[z])
            eq_m = wr * three * eu
            fp = half * (bi[z] + bj[z])
            fm = half * (bi[z] - bj[z])
            np_ = fp - wp * (fp - eq_p) + gw9cF * eu - gw * uF[z]
            nm = fm - wm * (fm - eq_m) + s_odd
            oi[z] = np_ + nm
            oj[z] = np_ - nm


@njit(**CALLEE_OPTIONS)
def _psm_row(buf, out, sidx, x, ys, zs, bw, sx_, sy_, sz_, ex_, ey_, ez_, nt, c, w, opp, prm, rho, ux, uy,
             uz, usq):
    """PSM blend (MISSION eq. 12, psm.py) on the solid cells of a row, from the plane buffers of the
    generated aa_step (B of cell (y, z) at y nz + z: the field's plane array; u_s there: the plane's
    slots copied in, or formed from the rigid bodies); writes the exchange over u_s.
    Pairwise (a, abar): f^eq(rho, u_s) = sym +- anti, likewise f^eq(rho, u) for Noble-Torczynski.
    ``usq`` holds 1.5 u^2 of the fluid velocity (from _collide_row); buffer column j is cell
    (x, ys[j], zs[j])."""
    Q, nz = buf.shape
    nzl = sidx.shape[2]
    one = prm[I_ONE]
    three = prm[I_THREE]
    p45 = prm[I_P45]
    p15 = prm[I_P15]
    for z in range(nz):
        if sidx[x, ys[z], zs[z]] < 0:
            continue
        cell = ys[z] * nzl + zs[z]
        b = bw[cell]  # the plane buffers are in the population dtype (the bulk kernels' ones)
        sx = sx_[cell]
        sy = sy_[cell]
        sz = sz_[cell]
        r = rho[z]
        usq_s = p15 * (sx * sx + sy * sy + sz * sz)
        fx = ux[z]
        fy = uy[z]
        fz = uz[z]
        usq_f = usq[z]
        fs = w[0] * r * (one - usq_s)
        if nt:
            fs += buf[0, z] - w[0] * r * (one - usq_f)
        out[0, z] = (one - b) * out[0, z] + b * fs
        ex = one - one
        ey = one - one
        ez = one - one
        for p in range(1, Q, 2):
            cx = c[p, 0]
            cy = c[p, 1]
            cz = c[p, 2]
            wr = w[p] * r
            eus = cx * sx + cy * sy + cz * sz
            sym = wr * (one + p45 * eus * eus - usq_s)
            anti = wr * three * eus
            fs_i = sym + anti
            fs_j = sym - anti
            if nt:
                euf = cx * fx + cy * fy + cz * fz
                symf = wr * (one + p45 * euf * euf - usq_f)
                antif = wr * three * euf
                fs_i += buf[p + 1, z] - (symf - antif)
                fs_j += buf[p, z] - (symf + antif)
            ff_i = out[p, z]
            ff_j = out[p + 1, z]
            out[p, z] = (one - b) * ff_i + b * fs_i
            out[p + 1, z] = (one - b) * ff_j + b * fs_j
            d = b * ((ff_i - fs_i) - (ff_j - fs_j))
            ex += cx * d
            ey += cy * d
            ez += cz * d
        ex_[cell] = ex
        ey_[cell] = ey
        ez_[cell] = ez


@njit(**ROW_OPTIONS)
def _off_diagonal_flux(buf, c, pofd):
    """The off-diagonal momentum flux of every buffer column: ``pofd[0, z] = sum_b c_bx c_by f_b``,
    ``pofd[1]`` the xz, ``pofd[2]`` the yz component (the pressure rule's Pi_Nt, index N + t - 1)."""
    Q, nz = buf.shape
    for k in range(3):
        for z in range(nz):
            pofd[k, z] = 0
    for b in range(1, Q):
        for k, (p, q) in enumerate(((0, 1), (0, 2), (1, 2))):
            cb = c[b, p] * c[b, q]
            if cb != 0:
                for z in range(nz):
                    pofd[k, z] += cb * buf[b, z]


@njit(**ROW_OPTIONS)
def _reflect_links(buf, out, links, nl, opp, z0, z1, kind, fc, c, w, face_val, prm, rho, ux, uy, uz, usq,
                   pofd):
    """The rule of face ``fc`` (kind 1 or 2) on the buffer columns z0 <= z < z1 for each of the links
    ``a = links[:nl]`` (one call for all the links a line's cells share: a call costs ~0.2 us beyond
    its cells, measured). Wall (1): f -= 6 w rho (c . u_w); pressure (2): anti-bounce-back with the even
    non-equilibrium correction, f = -f + 2 w rho_w s_w + (2 - omega+) ((f_a + f_abar)/2 - w rho s),
    s = 1 + 4.5 eu^2 - 1.5 u^2 at the cell's u, s_w the same at the velocity of the link's midpoint
    across the face, u + du, du = e_N sum_t c_t S_Nt with the strain rate S_Nt = -3 omega+ Pi^neq_Nt
    / (2 rho) of the cell's own populations, to first order in du (faces.py). ``pofd``: the cells'
    off-diagonal momentum flux (:func:`_off_diagonal_flux`; read by the pressure rule only)."""
    for li in range(nl):
        a = links[li]
        abar = opp[a]
        o = out[a]
        if kind == 1:
            cu = prm[I_ZERO]
            for wf in range(6):
                if fc & (1 << wf):
                    cu += c[a, 0] * face_val[wf, 0] + c[a, 1] * face_val[wf, 1] + c[a, 2] * face_val[wf, 2]
            s = prm[I_SIX] * w[a] * cu
            for zi in range(z0, z1):
                z = np.uintp(zi)  # unsigned: no negative-index wrap, the loop vectorises
                o[z] = o[z] - s * rho[z]
        else:
            wa = w[a]
            two_w_rho = prm[I_TWO] * wa * face_val[fc, 0]
            one = prm[I_ONE]
            half = prm[I_HALF]
            p45 = prm[I_P45]
            corr = prm[I_TWO] - prm[I_WP]
            p15 = prm[I_P15]
            k_strain = -p15 * prm[I_WP]  # S = -3 omega+ Pi^neq / (2 rho)
            cx = c[a, 0]
            cy = c[a, 1]
            cz = c[a, 2]
            nax = fc // 2  # the face's normal axis
            cn = c[a, nax]
            bi = buf[a]
            bj = buf[abar]
            u_n = ux if nax == 0 else (uy if nax == 1 else uz)
            # the two tangential axes ta < tb: c_at, u_t and Pi_Nt (pofd row N + t - 1) of each; a zero c_at
            # adds an exact zero to the shift
            ta = np.int64(1) if nax == 0 else np.int64(0)
            tb = np.int64(1) if nax == 2 else np.int64(2)
            c_ta = c[a, ta]
            c_tb = c[a, tb]
            u_ta = ux if ta == 0 else uy
            u_tb = uy if tb == 1 else uz
            p_ta = pofd[min(nax, ta) + max(nax, ta) - 1]
            p_tb = pofd[min(nax, tb) + max(nax, tb) - 1]
            for zi in range(z0, z1):
                z = np.uintp(zi)  # unsigned: no negative-index wrap, the loop vectorises
                r = rho[z]
                un = u_n[z]
                eu = cx * ux[z] + cy * uy[z] + cz * uz[z]
                s = one + p45 * eu * eu - usq[z]
                # the link's midpoint lies half a cell across the face and c_t / 2 along it: the normal
                # velocity there is u_N + sum_t c_t (du_N/dt) / 2, with du_N/dt = 2 S_Nt (flow through the
                # face normal to it: du_t/dN = 0)
                shift = (c_ta * k_strain * (p_ta[z] / r - un * u_ta[z])
                         + c_tb * k_strain * (p_tb[z] / r - un * u_tb[z]))
                # s at the midpoint, to first order in the shift (its square would bias the cell's
                # density by O(S^2) through the pair of links +-c_t, whose linear terms cancel)
                sw = s + (p45 + p45) * eu * cn * shift - (p15 + p15) * un * shift
                o[z] = -o[z] + two_w_rho * sw + corr * (half * (bi[z] + bj[z]) - wa * r * s)


@njit(**CALLEE_OPTIONS)
def _reflect(buf, out, x, y, shape, ci, c, w, opp, face_kind, face_val, prm, rho, ux, uy, uz, usq):
    """Apply the wall / pressure rule (faces.py) to the row's populations whose link leaves the box."""
    Q, nz = out.shape
    nx, ny = shape[0], shape[1]
    z_row = np.int64(0)  # a link test of the row's bulk (z inside); a variable, not a literal 0:
    # a literal argument compiles the callee once more, for Literal[int](0)
    pofd = np.empty((3, nz), buf.dtype)
    one = np.empty(1, np.int64)  # the link of each _reflect_links call
    n_one = np.int64(1)  # its link count: a variable (a literal 1 compiled _reflect_links twice more)
    flux = False  # pofd filled at the row's first pressure link (kind 2), not for walls only
    for a in range(1, Q):
        one[0] = a
        xn = x + ci[a, 0]
        yn = y + ci[a, 1]
        cz = ci[a, 2]
        k, fc = _link_kind(xn, yn, z_row, nx, ny, nz, face_kind)
        if k == 2 and not flux:
            _off_diagonal_flux(buf, c, pofd)
            flux = True
        if k != 0 and nz > 2:
            _reflect_links(buf, out, one, n_one, opp, z_row + 1, nz - 1, k, fc, c, w, face_val, prm, rho, ux,
                           uy, uz, usq, pofd)
        for z in (0, nz - 1):
            k2, fc2 = _link_kind(xn, yn, z + cz, nx, ny, nz, face_kind)
            if k2 == 2 and not flux:
                _off_diagonal_flux(buf, c, pofd)
                flux = True
            if k2 != 0:
                _reflect_links(buf, out, one, n_one, opp, z, z + 1, k2, fc2, c, w, face_val, prm, rho, ux, uy,
                               uz, usq, pofd)
            if nz == 1:
                break


@njit(**ROW_OPTIONS)
def _gather_line(f, x, ys, z, parity, ci, opp, face_kind, buf):
    """Pre-collision populations of the cells (x, ys[j], z) into buf[:, j]. The rows ys are bulk rows
    (``bulk_row``): their x and y neighbours are inside the box or periodic images, so only the z
    part of a link can leave the box and every cell of the line has the same link kinds."""
    Q, nx, ny, nz = f.shape
    n = ys.shape[0]
    for a in range(Q):
        if parity == 0 or a == 0:
            for j in range(n):
                buf[a, j] = f[a, x, ys[j], z]
            continue
        zs = z - ci[a, 2]
        k, fc = _link_kind(x, ys[0], zs, nx, ny, nz, face_kind)
        if k != 0:
            for j in range(n):
                buf[a, j] = f[a, x, ys[j], z]
            continue
        xs = (x - ci[a, 0]) % nx
        zs = zs % nz
        ao = opp[a]
        cy = ci[a, 1]
        for j in range(n):
            yy = ys[j] - cy  # periodic wrap by a compare, not an integer division per cell
            if yy < 0:
                yy += ny
            elif yy >= ny:
                yy -= ny
            buf[a, j] = f[ao, xs, yy, zs]


@njit(**ROW_OPTIONS)
def _scatter_line(f, x, ys, z, parity, ci, opp, face_kind, out):
    """Write the post-collision columns out[:, j] of cells (x, ys[j], z) to their AA destinations."""
    Q, nx, ny, nz = f.shape
    n = ys.shape[0]
    for a in range(Q):
        ao = opp[a]
        if parity == 0 or a == 0:
            for j in range(n):
                f[ao, x, ys[j], z] = out[a, j]
            continue
        zd = z + ci[a, 2]
        k, fc = _link_kind(x, ys[0], zd, nx, ny, nz, face_kind)
        if k != 0:
            for j in range(n):
                f[ao, x, ys[j], z] = out[a, j]
            continue
        xd = (x + ci[a, 0]) % nx
        zd = zd % nz
        cy = ci[a, 1]
        for j in range(n):
            yy = ys[j] + cy
            if yy < 0:
                yy += ny
            elif yy >= ny:
                yy -= ny
            f[a, xd, yy, zd] = out[a, j]


@njit(**CALLEE_OPTIONS)
def _reflect_line(buf, out, x, ys, z, shape, ci, c, w, opp, face_kind, face_val, prm, rho, ux, uy, uz, usq):
    """Wall / pressure rule (faces.py) on the line's cells for each population whose link leaves the
    box. The line holds all of a plane's bulk rows (ascending y; on the odd step their x and y links
    stay inside or land on swapped slots, see _gather_line and wall_swaps.py). A link's kind is the
    same for the cells between the y faces; a cell of row 0 or ny - 1 (only the first and the last can
    be) has its own: on a resting y wall's face, a link through both that wall and the z face is a
    wall link, as in _reflect."""
    Q = out.shape[0]
    nx, ny, nz = shape[0], shape[1], shape[2]
    n = ys.shape[0]
    jlo = np.int64(1) if ys[0] == 0 or ys[0] == ny - 1 else np.int64(0)  # [jlo, jhi): between the faces
    jhi = np.int64(n - 1) if n >= 2 and ys[n - 1] == ny - 1 else np.int64(n)
    pofd = np.empty((3, n), buf.dtype)
    # each link's parts: the first cell (if on a y face), the cells between, the last (if);
    # neighbouring parts of one link kind and face are one part. Parts that span the same cells with
    # the same kind and face -- on a plane of bulk rows with periodic x, y, every link through the z
    # face -- then take one _reflect_links call
    parts = np.empty((5, 3 * Q), np.int64)  # (link, j0, j1, kind, face) of each part through a face
    npart = 0
    for a in range(1, Q):
        j0 = np.int64(0)
        k0, f0 = _link_kind(x + ci[a, 0], ys[0] + ci[a, 1], z + ci[a, 2], nx, ny, nz, face_kind)
        for part in range(1, 4):
            if part < 3:
                j = jlo if part == 1 else jhi
                if j <= j0 or j >= n:
                    continue
                k1, f1 = _link_kind(x + ci[a, 0], ys[j] + ci[a, 1], z + ci[a, 2], nx, ny, nz, face_kind)
                if k1 == k0 and f1 == f0:
                    continue
            else:
                j = np.int64(n)
                k1, f1 = k0, f0
            if k0 != 0:
                parts[0, npart] = a
                parts[1, npart] = j0
                parts[2, npart] = j
                parts[3, npart] = k0
                parts[4, npart] = f0
                npart += 1
            j0, k0, f0 = j, k1, f1
    flux = False  # pofd filled at the line's first pressure part (kind 2), not for walls only
    links = np.empty(Q, np.int64)
    for i in range(npart):
        if parts[0, i] < 0:  # taken by an earlier group
            continue
        nl = np.int64(0)  # not a literal 0: the call below would compile for Literal[int](0) too
        for m in range(i, npart):
            if (parts[0, m] >= 0 and parts[1, m] == parts[1, i] and parts[2, m] == parts[2, i]
                    and parts[3, m] == parts[3, i] and parts[4, m] == parts[4, i]):
                links[nl] = parts[0, m]
                nl += 1
                if m > i:
                    parts[0, m] = -1
        if parts[3, i] == 2 and not flux:
            _off_diagonal_flux(buf, c, pofd)
            flux = True
        _reflect_links(buf, out, links, nl, opp, parts[1, i], parts[2, i], parts[3, i], parts[4, i], c, w,
                       face_val, prm, rho, ux, uy, uz, usq, pofd)


@njit(**EXACT_OPTIONS)
def body_velocity_plane(sx, sy, sz, e0, e1, ent_p, ent_ii, ent_r, meta, rw, bx, bv, bom):
    """u_s of a plane's slots from the rigid motion of its entries e0 <= e < e1, added into the plane
    buffers (zero at the plane's start; psm.body_runs: entry e's runs ent_r[e, 0] <= r < ent_r[e, 1],
    run r on the cells meta[r, 0] + t, shares rw[r, t], padded lanes share 0 and add an exact
    zero): u_s,c = sum_p w_pc (v_p + omega_p x (x_c -
    x_p)). With x_c - x_p = (cx, j + y0, k + z0) on an entry, u_p = a + (wy k - wz j, -wx k, wx j) and a
    once per entry: per pair the sums of solid_fraction._update_velocity, in its order (no fastmath:
    the same bits). A run is LANES wide: its lane loop vectorises with no remainder (runs of the
    pairs' own lengths, ~6 on the coupled bench's bed, spent their time in loop overhead). The lane
    count is read from ``rw``'s shape, not the constant: with a constant trip count LLVM unrolls the
    loop fully before the loop vectoriser sees it, and the unrolled lanes stay scalar (0.50 against
    0.13-0.21 ms for the bed's 34 000 runs on one core, measured). The lane offset t goes to float64
    through int32: AVX2 converts packed int32 to double, not int64, which the loop converted lane by
    lane (the same values; 0.60 -> 0.46 ms for the bed's runs, one core, in a slow phase)."""
    lanes = rw.shape[1]
    for e in range(e0, e1):
        p = ent_p[e]
        ecx = ent_ii[e] + 0.5 - bx[p, 0]
        ey0 = 0.5 - bx[p, 1]
        ez0 = 0.5 - bx[p, 2]
        wx, wy, wz = bom[p, 0], bom[p, 1], bom[p, 2]
        ax = bv[p, 0] + wy * ez0 - wz * ey0
        ay = bv[p, 1] + wz * ecx - wx * ez0
        az = bv[p, 2] + wx * ey0 - wy * ecx
        for r in range(ent_r[e, 0], ent_r[e, 1]):
            cl0 = np.uintp(meta[r, 0])
            jj = np.float64(meta[r, 1])
            k0 = np.float64(meta[r, 2])
            for t in range(lanes):
                cl = cl0 + np.uintp(t)
                wt = rw[r, t]
                kk = k0 + np.float64(np.int32(t))
                sx[cl] += wt * (ax + wy * kk - wz * jj)
                sy[cl] += wt * (ay - wx * kk)
                sz[cl] += wt * (az + wx * jj)


@njit(**EXACT_OPTIONS)
def body_loads_plane(sx, sy, sz, e0, e1, ent_p, ent_ii, ent_r, meta, rw, bx, part6, acc):
    """Each entry's force and torque (about the mapped centre) from the exchange E in the plane buffers,
    into part6[e]: F = sum_c w E_c, T = (cx, y0, z0) x F + sum_c (0, j, k) x w E_c (forces._loads's
    first pass). Summed per lane of the runs (``acc`` (6, LANES) scratch), the lanes then added in a
    fixed order: vector sums, deterministic for a given map, equal to the pair-by-pair sums of
    forces.hydrodynamic_loads to round-off (tests/coupling/test_dense_field.py). The lane count from
    ``rw``'s shape, as in body_velocity_plane (0.56 against 0.20 ms on the bed, one core). No Numba
    function is called inside: a callee per run or per entry is not inlined and pays a call and the
    reference counts of its array arguments each time."""
    lanes = rw.shape[1]
    for e in range(e0, e1):
        for a in range(6):
            for t in range(lanes):
                acc[a, t] = 0.0
        for r in range(ent_r[e, 0], ent_r[e, 1]):
            cl0 = np.uintp(meta[r, 0])
            jj = np.float64(meta[r, 1])
            k0 = np.float64(meta[r, 2])
            for t in range(lanes):
                cl = cl0 + np.uintp(t)
                wt = rw[r, t]
                kk = k0 + np.float64(np.int32(t))
                gx = wt * sx[cl]
                gy = wt * sy[cl]
                gz = wt * sz[cl]
                acc[0, t] += gx
                acc[1, t] += gy
                acc[2, t] += gz
                acc[3, t] += jj * gz - kk * gy  # (0, j, k) x w E
                acc[4, t] += kk * gx
                acc[5, t] -= jj * gx
        fx = fy = fz = tx = ty = tz = 0.0  # the lanes added in order (a fixed order: deterministic)
        for t in range(lanes):
            fx += acc[0, t]
            fy += acc[1, t]
            fz += acc[2, t]
            tx += acc[3, t]
            ty += acc[4, t]
            tz += acc[5, t]
        p = ent_p[e]
        ecx = ent_ii[e] + 0.5 - bx[p, 0]
        ey0 = 0.5 - bx[p, 1]
        ez0 = 0.5 - bx[p, 2]
        part6[e, 0] = fx
        part6[e, 1] = fy
        part6[e, 2] = fz
        part6[e, 3] = tx + ey0 * fz - ez0 * fy  # + (ecx, ey0, ez0) x F
        part6[e, 4] = ty + ez0 * fx - ecx * fz
        part6[e, 5] = tz + ecx * fy - ey0 * fx


@njit(**CALLEE_OPTIONS)
def bulk_row(x, y, nx, ny, nz, face_kind):
    """True if row (x, y) has no link through a non-periodic x or y face and z has a bulk (nz > 2)."""
    if nz <= 2:
        return False
    if face_kind[0] != 0 and x == 0:
        return False
    if face_kind[1] != 0 and x == nx - 1:
        return False
    if face_kind[2] != 0 and y == 0:
        return False
    if face_kind[3] != 0 and y == ny - 1:
        return False
    return True


@njit(**ENTRY_OPTIONS)
def aa_populations(x0, x1, f, parity, ci, opp, face_kind, out):
    """Natural-layout pre-collision populations f_a(x) whatever the AA parity (copy into out), planes
    x0 <= x < x1 (serial, no GIL: fluid.run_slabs splits the planes over threads)."""
    Q, nx, ny, nz = f.shape
    for x in range(x0, x1):
        buf = np.empty((Q, nz), np.float64)
        for y in range(ny):
            _gather_row(f, x, y, parity, ci, opp, face_kind, buf)
            for a in range(Q):  # element loops, not slice assignment: see aa_moments
                for z in range(nz):
                    out[a, x, y, z] = buf[a, z]


@njit(**ENTRY_OPTIONS)
def aa_moments(x0, x1, f, parity, ci, c, opp, face_kind, prm, rho_out, u_out):
    """rho and Guo-shifted u of the current state, whatever the AA parity, planes x0 <= x < x1 (serial,
    no GIL: fluid.run_slabs splits the planes over threads; a prange here cost ~1.3 s more compile)."""
    Q, nx, ny, nz = f.shape
    for x in range(x0, x1):
        buf = np.empty((Q, nz), np.float64)
        rho = np.empty(nz, np.float64)
        ux = np.empty(nz, np.float64)
        uy = np.empty(nz, np.float64)
        uz = np.empty(nz, np.float64)
        for y in range(ny):
            _gather_row(f, x, y, parity, ci, opp, face_kind, buf)
            _moments_row(buf, c, prm, rho, ux, uy, uz)
            # element loops, not slice assignment: numba >= 0.68 compiles a shape-mismatch error
            # message (int and str formatting) for a slice assignment, ~3.6 s of cold compile once per
            # process (measured), for a check these equal lengths never fail
            for z in range(nz):
                rho_out[x, y, z] = rho[z]
                u_out[0, x, y, z] = ux[z]
                u_out[1, x, y, z] = uy[z]
                u_out[2, x, y, z] = uz[z]


@njit(**ENTRY_OPTIONS)
def aa_check(x0, x1, f, parity, ci, c, opp, face_kind, prm, has_solid, solid_index, phi, out):
    """Stability reduction of the planes x0 <= x < x1 in one pass, no field written (fluid.check_state;
    the moments exactly as aa_moments stores them, rounded to the population dtype, in float64 from
    there): ``out[x0]`` = (max |u|^2, its flat
    cell index, max |rho - 1| over the cells that hold fluid, first flat cell whose rho is not finite,
    first whose |u|^2 is not finite; -1 where none). With ``has_solid``, a cell whose slot
    ``solid_index`` has phi = 1 (inside a grain: no physical fluid) is left out of max |rho - 1|,
    not out of the NaN/Inf and velocity checks. Cells are scanned in flat order, so "first" and the
    arg max (first of ties) do not depend on how the planes are split over threads."""
    Q, nx, ny, nz = f.shape
    buf = np.empty((Q, nz), np.float64)
    rho = np.empty(nz, np.float64)
    ux = np.empty(nz, np.float64)
    uy = np.empty(nz, np.float64)
    uz = np.empty(nz, np.float64)
    m4 = np.empty(4, f.dtype)  # one cell's moments rounded as aa_moments stores them
    umax2 = -1.0
    imax = -1
    drho = 0.0
    bad_r = -1
    bad_u = -1
    for x in range(x0, x1):
        for y in range(ny):
            _gather_row(f, x, y, parity, ci, opp, face_kind, buf)
            _moments_row(buf, c, prm, rho, ux, uy, uz)
            base = (x * ny + y) * nz
            for z in range(nz):
                m4[0] = rho[z]
                m4[1] = ux[z]
                m4[2] = uy[z]
                m4[3] = uz[z]
                r = np.float64(m4[0])
                if not np.isfinite(r):
                    if bad_r < 0:
                        bad_r = base + z
                    continue
                vx = np.float64(m4[1])
                vy = np.float64(m4[2])
                vz = np.float64(m4[3])
                u2 = vx * vx + vy * vy + vz * vz
                if not np.isfinite(u2):
                    if bad_u < 0:
                        bad_u = base + z
                    continue
                if u2 > umax2:
                    umax2 = u2
                    imax = base + z
                d = abs(r - 1.0)
                if d > drho:
                    if has_solid:
                        k = solid_index[x, y, z]
                        if k >= 0 and phi[k] >= 1.0:
                            continue
                    drho = d
    out[x0, 0] = umax2
    out[x0, 1] = imax
    out[x0, 2] = drho
    out[x0, 3] = bad_r
    out[x0, 4] = bad_u
