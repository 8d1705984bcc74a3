"""Compiled (numba) kernels of the step hot path: blade signed distance, the condensed contact
Newton iteration, the per-step contact phase around it and the Prony history recursion.

A step of :class:`envs.tissue.model.TissueModel` calls, in order: :func:`history_rhs` (history
force in the factor's elimination order), :func:`contact_select` (screening) and
:func:`contact_phase`, the contact phase in one call, which runs :func:`contact_set` (selected
nodes and their compliance slots), :func:`contact_gather` (condensed compliance, free
prediction, anchors and warm start of the selected nodes), :func:`contact_solve`
(:func:`contact_newton` with its fallbacks, :func:`contact_post`), :func:`contact_scatter`
(forces applied through the cached compliance columns, re-screening) and :func:`contact_account`
(nodal force vectors, resultants, anchors, friction and blade work); then :func:`history_step`
per block (du, the K_G product :func:`csr_matvec`, :func:`history_update`). New compliance
columns come from :func:`band_solve_many` (through :class:`envs.tissue.solver.SPDSolver`). Each
replaces a sequence of small NumPy calls (~1-5 us each on the development machine, and ~1 us for
every array that crosses back into Python); the remaining step time is the banded triangular
solves, the compliance-column product and the K_G product, which are memory-bound. Reference
semantics: :func:`envs.tissue.blade.signed_distance` and :func:`envs.tissue.contact.nodal_forces`
(NumPy versions, used by the tests to check these).
"""

from __future__ import annotations

import numpy as np

from envs.numba_cache import kernel

__all__ = ["edge_normals", "gaps", "contact_newton", "contact_solve", "candidate_gaps", "history_rhs",
           "history_update", "history_step", "csr_matvec", "gather_compliance", "contact_post",
           "contact_summary", "blade_work", "contact_select", "contact_set", "contact_gather",
           "contact_scatter", "contact_account", "contact_phase", "band_solve_many",
           "max_element_tresca", "contact_jump"]


def edge_normals(verts: np.ndarray) -> np.ndarray:
    """(M, 2) outward unit normals of the edges of a counter-clockwise polygon."""
    e = np.roll(verts, -1, axis=0) - verts
    le = np.linalg.norm(e, axis=1)
    return np.column_stack([e[:, 1], -e[:, 0]]) / le[:, None]


#: m, the tolerance of :func:`_entry_face`: faces whose lines a contact node's anchor lies
#: equally far outside of to within it are tied (the anchor is at their vertex), and the
#: anchor's projection may pass a face's end by it; the round-off of the local coordinates
#: (differences of positions ~1e-2 m: ~1e-18 m) is far below it
ENTRY_TIE = 1e-12


@kernel
def _sd(py, pz, V, NR, r):
    """Signed distance, outward normal (ny, nz) and curvature of one point (local frame): the
    nearest face of a point inside (:func:`_sd_entry` without an entry point)."""
    return _sd_entry(py, pz, 0.0, 0.0, False, V, NR, r)


@kernel
def _sd_entry(py, pz, y_in, z_in, entry, V, NR, r):
    """Signed distance, outward normal (ny, nz) and curvature of one point (local frame).

    With ``entry`` (the point's entry point (y_in, z_in): a contact node's anchor) a point of a
    sharp blade (r = 0) that entered through a face (:func:`_entry_face`) meets that face's
    half-plane (semantics of ``signed_distance(..., entry=)`` in :mod:`envs.tissue.blade`).

    ``NR`` holds the M edge normals of the polygon ``V``; a half model's obstacle adds one row
    (w, 0): the symmetry wall y >= w of the mirrored half. The obstacle is then the union of
    the polygon (the half blade of :func:`envs.tissue.blade.half_blade_core`, which holds all
    of y >= 0 above the edge) and the wall, whose signed distance is exact and continuous:
    below the edge (outside the polygon) a point past the wall exits through the wall (-y);
    inside the polygon past the wall it exits through the flank or around the union's concave
    corner at the edge (w, 0), never through the polygon's flat bottom (the wall is behind it).
    Without the wall a released cut-plane node that strayed past the plane below the edge slid
    away along that flat bottom."""
    M = V.shape[0]
    g, ny, nz, kap = _sd_polygon(py, pz, y_in, z_in, entry, V, NR, r)
    if NR.shape[0] == M or py <= NR[M, 0]:
        return g, ny, nz, kap
    w = NR[M, 0]
    if g > 0.0:
        return w - py, -1.0, 0.0, 0.0
    cy = w - py
    cz = -pz
    dc = np.sqrt(cy * cy + cz * cz)
    if nz > 1.0 - 1e-12 or dc < -g:  # the nearest polygon edge is the bottom, or the corner wins
        # concave corner: the normal turns against the motion, d n / d p = -(1/dc) t t^T
        return -dc, cy / dc, cz / dc, -1.0 / max(dc, 1e-9)
    return g, ny, nz, kap


@kernel
def _friction_coefficient(py, M, NR, mu):
    """Coulomb coefficient of a contact node at local y ``py`` (m) against the obstacle of
    :func:`_sd` with an M-vertex polygon: 0 past a half model's symmetry wall (a released
    cut-plane node that crossed the plane meets its own mirror image, the other half's face,
    which moves with it: no relative slip, no friction), else ``mu``. With friction there, the
    wall's concave corner at the edge held a released node at the edge's lowest point and
    carried it down with the blade (the surface node 0.76 mm deep at mu 0.2, 1 ms steps),
    until it snapped back up the flank."""
    if NR.shape[0] > M and py > NR[M, 0]:
        return 0.0
    return mu


@kernel
def _friction_coefficients(X, u, bp, M, NR, mu, out):
    """:func:`_friction_coefficient` of the m nodes at X (m, 2) + u (m, 3) with the blade at
    bp, into ``out`` (m,) in place; returns it."""
    for i in range(X.shape[0]):
        out[i] = _friction_coefficient(X[i, 0] + u[i, 0] - bp[0], M, NR, mu)
    return out


@kernel
def _entry_face(y_in, z_in, V, NR, M):
    """Index of the face of the polygon V (its first M rows of edge normals NR) through which a
    point entered it from (y_in, z_in), or -1 where (y_in, z_in) lies beyond that face's ends:
    the face whose line (y_in, z_in) lies farthest outside of; among faces tied to ENTRY_TIE (a
    vertex), the one facing deepest into the material (the largest normal z component); the
    projection may pass the face's ends by ENTRY_TIE. Semantics of
    :func:`envs.tissue.blade.entry_face`."""
    best = -1e300
    for k in range(M):
        le = (y_in - V[k, 0]) * NR[k, 0] + (z_in - V[k, 1]) * NR[k, 1]
        if le > best:
            best = le
    kin = 0
    nz_max = -2.0
    for k in range(M):
        le = (y_in - V[k, 0]) * NR[k, 0] + (z_in - V[k, 1]) * NR[k, 1]
        if le >= best - ENTRY_TIE and NR[k, 1] > nz_max:
            nz_max = NR[k, 1]
            kin = k
    k1 = kin + 1 if kin + 1 < M else 0
    ey = V[k1, 0] - V[kin, 0]
    ez = V[k1, 1] - V[kin, 1]
    length = np.sqrt(ey * ey + ez * ez)
    along = ((y_in - V[kin, 0]) * ey + (z_in - V[kin, 1]) * ez) / length
    if along < -ENTRY_TIE or along > length + ENTRY_TIE:
        return -1
    return kin


@kernel
def _sd_polygon(py, pz, y_in, z_in, entry, V, NR, r):
    """Signed distance, outward normal and curvature of one point to the rounded polygon V (with
    ``entry`` and ``r`` = 0: to the half-plane of the face it entered through from
    (y_in, z_in) where that distance is <= 0, see :func:`_sd_entry`)."""
    M = V.shape[0]
    inside = True
    best = -1e300
    kin = 0
    dmin = 1e300
    cy = 0.0
    cz = 0.0
    tmin = 0.5
    kmin = 0
    for k in range(M):
        ay = V[k, 0]
        az = V[k, 1]
        k1 = k + 1 if k + 1 < M else 0
        ey = V[k1, 0] - ay
        ez = V[k1, 1] - az
        dy = py - ay
        dz = pz - az
        line = dy * NR[k, 0] + dz * NR[k, 1]
        if line > 0.0:
            inside = False
        if line > best:
            best = line
            kin = k
        t = (dy * ey + dz * ez) / (ey * ey + ez * ez)
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
        qy = py - (ay + t * ey)
        qz = pz - (az + t * ez)
        dd = np.sqrt(qy * qy + qz * qz)
        if dd < dmin:
            dmin = dd
            cy = qy
            cz = qz
            tmin = t
            kmin = k
    if entry and r == 0.0:
        ka = _entry_face(y_in, z_in, V, NR, M)
        if ka >= 0:
            la = (py - V[ka, 0]) * NR[ka, 0] + (pz - V[ka, 1]) * NR[ka, 1]
            if la <= 0.0:
                return la, NR[ka, 0], NR[ka, 1], 0.0
    if inside:
        return best - r, NR[kin, 0], NR[kin, 1], 0.0
    if dmin < 1e-300:
        return -r, NR[kmin, 0], NR[kmin, 1], 0.0
    kap = 0.0
    if tmin <= 0.0 or tmin >= 1.0:
        kap = 1.0 / max(dmin, 1e-9)
    return dmin - r, cy / dmin, cz / dmin, kap


@kernel
def gaps(P, by, bz, V, NR, r):
    """(n,) signed distances of global points P (n, 2) to the blade at (by, bz)."""
    n = P.shape[0]
    out = np.empty(n)
    for i in range(n):
        out[i] = _sd(P[i, 0] - by, P[i, 1] - bz, V, NR, r)[0]
    return out


@kernel
def _forces(X, u, bp, V, NR, r, anc, kn, kt, mu, f, jac, gap, nrm, sT, pn, slip):
    """Penalty/Coulomb nodal forces f (m, 3) and their Jacobian jac (m, 3, 3) = d f / d u, in
    place (semantics of :func:`envs.tissue.contact.nodal_forces`); scalar code, no allocation."""
    m = X.shape[0]
    for i in range(m):
        py = X[i, 0] + u[i, 0]
        pz = X[i, 1] + u[i, 1]
        g, ny, nz, kap = _sd_entry(py - bp[0], pz - bp[1], anc[i, 0], anc[i, 1], True, V, NR, r)
        gap[i] = g
        nrm[i, 0] = ny
        nrm[i, 1] = nz
        for a in range(3):
            f[i, a] = 0.0
            sT[i, a] = 0.0
            for b in range(3):
                jac[i, a, b] = 0.0
        slip[i] = False
        pn[i] = 0.0
        if g >= 0.0:
            continue
        p = -kn[i] * g
        pn[i] = p
        s0 = py - (bp[0] + anc[i, 0])
        s1 = pz - (bp[1] + anc[i, 1])
        s2 = u[i, 2] - (bp[2] + anc[i, 2])
        sdn = s0 * ny + s1 * nz
        st0 = s0 - sdn * ny
        st1 = s1 - sdn * nz
        st2 = s2
        sn = np.sqrt(st0 ** 2 + st1 ** 2 + st2 ** 2)
        sT[i, 0] = st0
        sT[i, 1] = st1
        sT[i, 2] = st2
        mu_i = _friction_coefficient(py - bp[0], V.shape[0], NR, mu)
        is_slip = kt[i] * sn > mu_i * p
        slip[i] = is_slip
        if is_slip:
            h0 = st0 / sn
            h1 = st1 / sn
            h2 = st2 / sn
            f[i, 0] = p * ny - mu_i * p * h0
            f[i, 1] = p * nz - mu_i * p * h1
            f[i, 2] = -mu_i * p * h2
        else:
            f[i, 0] = p * ny - kt[i] * st0
            f[i, 1] = p * nz - kt[i] * st1
            f[i, 2] = -kt[i] * st2
        # d n / d p = kap t t^T with the in-plane tangent t = (-nz, ny, 0)
        ty = -nz
        tz = ny
        Dyy = kap * ty * ty
        Dyz = kap * ty * tz
        Dzz = kap * tz * tz
        Dns0 = Dyy * s0 + Dyz * s1
        Dns1 = Dyz * s0 + Dzz * s1
        # dsT = d s_T / d u (rows a, columns b), x row/column: (0, 0, 1)
        d00 = 1.0 - ny * ny - ny * Dns0 - sdn * Dyy
        d01 = -ny * nz - ny * Dns1 - sdn * Dyz
        d10 = -nz * ny - nz * Dns0 - sdn * Dyz
        d11 = 1.0 - nz * nz - nz * Dns1 - sdn * Dzz
        k = kn[i]
        jac[i, 0, 0] = -k * ny * ny + p * Dyy
        jac[i, 0, 1] = -k * ny * nz + p * Dyz
        jac[i, 1, 0] = -k * nz * ny + p * Dyz
        jac[i, 1, 1] = -k * nz * nz + p * Dzz
        if is_slip:
            # Q = I - h h^T; jac += mu kn h n^T - (mu p / sn) Q dsT
            c = mu_i * p / sn
            q00 = 1.0 - h0 * h0
            q01 = -h0 * h1
            q02 = -h0 * h2
            q11 = 1.0 - h1 * h1
            q12 = -h1 * h2
            q22 = 1.0 - h2 * h2
            mk = mu_i * k
            jac[i, 0, 0] += mk * h0 * ny - c * (q00 * d00 + q01 * d10)
            jac[i, 0, 1] += mk * h0 * nz - c * (q00 * d01 + q01 * d11)
            jac[i, 0, 2] += -c * q02
            jac[i, 1, 0] += mk * h1 * ny - c * (q01 * d00 + q11 * d10)
            jac[i, 1, 1] += mk * h1 * nz - c * (q01 * d01 + q11 * d11)
            jac[i, 1, 2] += -c * q12
            jac[i, 2, 0] += mk * h2 * ny - c * (q02 * d00 + q12 * d10)
            jac[i, 2, 1] += mk * h2 * nz - c * (q02 * d01 + q12 * d11)
            jac[i, 2, 2] += -c * q22
        else:
            kt_ = kt[i]
            jac[i, 0, 0] -= kt_ * d00
            jac[i, 0, 1] -= kt_ * d01
            jac[i, 1, 0] -= kt_ * d10
            jac[i, 1, 1] -= kt_ * d11
            jac[i, 2, 2] -= kt_


@kernel
def _residual(u, u_free, W, f, R):
    """R = u - u_free - W f in place; returns (max |R|, |R|^2, W f)."""
    m = u.shape[0]
    fr = f.ravel()
    Wf = W @ fr
    rn = 0.0
    r2 = 0.0
    for i in range(m):
        for a in range(3):
            v = u[i, a] - u_free[i, a] - Wf[3 * i + a]
            R[i, a] = v
            r2 += v * v
            if abs(v) > rn:
                rn = abs(v)
    return rn, r2, Wf


@kernel
def _w_jac(W, jac, A):
    """(3m, 3k) the columns of W df/du of the nodes A (k,): W[:, 3A..3A+2] jac_A."""
    n3 = W.shape[0]
    k = A.shape[0]
    out = np.empty((n3, 3 * k))
    for row in range(n3):
        for ja in range(k):
            j = A[ja]
            for c in range(3):
                acc = 0.0
                for b in range(3):
                    acc += W[row, 3 * j + b] * jac[j, b, c]
                out[row, 3 * ja + c] = acc
    return out


#: from this size of the contact Newton's matrix on (3 x the nodes in contact) LAPACK's blocked
#: dgesv (np.linalg.solve) beats the unblocked elimination of _lu_solve_small despite its call
#: cost: 35 against 73 us at 60 unknowns, 74 against 181 us at 90 (a deep cut's 20-30 face
#: nodes); 13 against 8.5 us at 30
LAPACK_MIN_SIZE = 36


@kernel
def _lu_solve_small(J, b):
    """Solve J x = b (n <= ~60) in place: J is overwritten by its LU factors, b by x. Gaussian
    elimination with partial pivoting (LAPACK dgesv's algorithm, unblocked): at the contact
    Newton's sizes (n = 3 x 1-8 nodes in contact) np.linalg.solve spends most of its ~2.5 us on
    the call and its copies. Raises ValueError on an exactly singular J (I - W df/du is not:
    its eigenvalues are >= 1 for the penalty's normal and stick parts)."""
    n = J.shape[0]
    for k in range(n):
        p = k
        amax = abs(J[k, k])
        for i in range(k + 1, n):
            if abs(J[i, k]) > amax:
                amax = abs(J[i, k])
                p = i
        if amax == 0.0:
            raise ValueError("contact Newton: singular iteration matrix")
        if p != k:
            for j in range(n):
                t = J[k, j]
                J[k, j] = J[p, j]
                J[p, j] = t
            t = b[k]
            b[k] = b[p]
            b[p] = t
        inv = 1.0 / J[k, k]
        for i in range(k + 1, n):
            lik = J[i, k] * inv
            if lik != 0.0:
                for j in range(k + 1, n):
                    J[i, j] -= lik * J[k, j]
                b[i] -= lik * b[k]
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= J[i, j] * b[j]
        b[i] = acc / J[i, i]


@kernel
def _newton_direction(W, jac, gap, R, want_inverse):
    """The Newton step du (m, 3) of the condensed contact residual R = u - u_free - W f(u):
    (I - W jac) du = -R, and, with ``want_inverse``, the inverse of I - W jac (3m, 3m).

    A node out of contact (gap >= 0) has jac = 0, so its columns of the matrix are those of the
    identity: only the block of the nodes in contact, A, is solved (3|A| unknowns instead of
    3m; a cut's set holds about twice as many screened nodes as contacts, so this is ~8x fewer
    flops), and the others follow explicitly, du_I = -R_I + W_IA jac_A du_A. The inverse is
    assembled from the same blocks: [[M, 0], [W_IA jac_A M, I]] with M = (I - W jac)_AA^-1."""
    m = gap.shape[0]
    A = np.flatnonzero(gap < 0.0)
    k = A.shape[0]
    du = -R.copy()
    Jinv = np.zeros((0, 0))
    if k == 0:
        if want_inverse:
            Jinv = np.eye(3 * m)
        return du, Jinv
    WjA = _w_jac(W, jac, A)
    rows = np.empty(3 * k, dtype=np.int64)
    rhs = np.empty(3 * k)
    for ia in range(k):
        for a in range(3):
            rows[3 * ia + a] = 3 * A[ia] + a
            rhs[3 * ia + a] = -R[A[ia], a]
    J = np.eye(3 * k) - WjA[rows]  # (I - W df/du) on the nodes in contact
    if want_inverse:
        M = np.linalg.inv(J)
        duA = M @ rhs
    elif 3 * k > LAPACK_MIN_SIZE:
        duA = np.linalg.solve(J, rhs)
    else:
        duA = rhs
        _lu_solve_small(J, duA)
    for i in range(m):
        if gap[i] >= 0.0:
            for a in range(3):  # + (W jac du)_i
                acc = 0.0
                for c in range(3 * k):
                    acc += WjA[3 * i + a, c] * duA[c]
                du[i, a] += acc
    for ia in range(k):
        for a in range(3):
            du[A[ia], a] = duA[3 * ia + a]
    if want_inverse:
        # column block of A: W_IA jac_A M below M; the other columns: the identity's
        Jinv = np.eye(3 * m)
        WjAM = WjA @ M
        for ja in range(k):
            for c in range(3):
                col = 3 * A[ja] + c
                Jinv[col, col] = 0.0
                for row in range(3 * m):
                    Jinv[row, col] = WjAM[row, 3 * ja + c]
        for ia in range(k):
            for a in range(3):
                row = 3 * A[ia] + a
                for ja in range(k):
                    for c in range(3):
                        Jinv[row, 3 * A[ja] + c] = M[3 * ia + a, 3 * ja + c]
    return du, Jinv


@kernel
def _iterate_arrays(m):
    """Zeroed arrays of a contact iterate of m nodes: f (m, 3), jac (m, 3, 3), gap (m,),
    nrm (m, 2), sT (m, 3), pn (m,), slip (m,) bool, R (m, 3) (see :func:`_forces`)."""
    return (np.zeros((m, 3)), np.zeros((m, 3, 3)), np.zeros(m), np.zeros((m, 2)),
            np.zeros((m, 3)), np.zeros(m), np.zeros(m, dtype=np.bool_), np.zeros((m, 3)))


@kernel
def _take_iterate(u, f, jac, gap, nrm, sT, pn, slip, R, u_s, f_s, jac_s, gap_s, nrm_s, sT_s,
                  pn_s, slip_s, R_s):
    """Copy a contact iterate (u_s, ..., R_s: the arrays of :func:`_forces` and the residual)
    into (u, ..., R) in place."""
    u[:, :] = u_s
    f[:, :] = f_s
    jac[:, :, :] = jac_s
    gap[:] = gap_s
    nrm[:, :] = nrm_s
    sT[:, :] = sT_s
    pn[:] = pn_s
    slip[:] = slip_s
    R[:, :] = R_s


#: a full Newton step that moves a node into (or out of) contact stops where the linear model
#: puts that node this fraction of the full step's penetration (or clearance) past the blade's
#: surface (see :func:`contact_newton`)
KINK_OVERSHOOT = 1e-6
#: the chord start is kept while each chord iteration cuts the residual at least tenfold
CHORD_CONTRACTION = 0.1


@kernel
def _kink_step(gap, nrm, du, m):
    """The fraction (0, 1] of the Newton step du (m, 3) at which the first node changes from
    out of contact to in contact or back, by the linearised gap gap + n . du (1: none does),
    stopped KINK_OVERSHOOT of that node's full-step penetration (or clearance) past the
    surface so that it has changed state at the point taken."""
    step = 1.0
    for i in range(m):
        dg = nrm[i, 0] * du[i, 0] + nrm[i, 1] * du[i, 1]
        g1 = gap[i] + dg
        if gap[i] >= 0.0 and g1 < 0.0:
            a = (gap[i] - KINK_OVERSHOOT * g1) / -dg
        elif gap[i] < 0.0 and g1 > 0.0:
            a = (-gap[i] + KINK_OVERSHOOT * g1) / dg
        else:
            continue
        if a < step:
            step = a
    return step


@kernel
def _trial(X, u, du, step, u_free, W, bp, V, NR, r, anc, kn, kt, mu, ut, ft, jt, gt, nt, st, pt,
           slt, Rt):
    """The trial iterate ut = u + step du with its forces and residual in place (the arrays of
    :func:`_forces` and R); returns (max |R|, |R|^2, W f) of the trial."""
    m = u.shape[0]
    for i in range(m):
        for a in range(3):
            ut[i, a] = u[i, a] + step * du[i, a]
    _forces(X, ut, bp, V, NR, r, anc, kn, kt, mu, ft, jt, gt, nt, st, pt, slt)
    return _residual(ut, u_free, W, ft, Rt)


@kernel
def _converged(du, step, gap, act_prev, rn, tol):
    """(whether the contact iteration has converged, the contact set (m,) bool of the iterate):
    max |R| = ``rn`` and the last correction ``step`` du both <= ``tol`` (m) with the contact
    set of the previous iterate ``act_prev`` unchanged."""
    act = gap < 0.0
    same = True
    for i in range(gap.shape[0]):
        if act[i] != act_prev[i]:
            same = False
    return rn <= tol and np.max(np.abs(du)) * step <= tol and same, act


@kernel
def contact_newton(X, u_free, u_start, W, bp, V, NR, r, anc, kn, kt, mu, tol, max_iter, Jinv0,
                   have_jinv):
    """Newton iteration of the condensed contact problem (see envs.tissue.contact).

    ``Jinv0`` (3m, 3m) is the inverse iteration matrix of the previous step (used when
    ``have_jinv``): the iteration starts as a chord method with it and switches to full Newton
    (a fresh inverse) as soon as a chord iteration cuts the residual less than tenfold
    (``CHORD_CONTRACTION``), so a steady step costs O(m^2) per iteration instead of O(m^3).

    A full Newton step is first cut at the first node it moves into or out of contact
    (:func:`_kink_step`): past that point the force of that node is not the linear model's (a
    node out of contact has no stiffness in it), so the full step would be rejected and
    backtracking would halve the node's distance to the surface per iteration. Then Armijo
    backtracking on |R|^2 with a second-order correction (below). Converged when max |R| and
    the last correction are <= ``tol`` with an unchanged contact set: the correction test
    costs one more (quadratically convergent) iteration, which the force needs, since its
    error is k_n times that of u (a 20 GPa bone's k_n turns a 1e-12 m residual into 3e-4 of
    the force).

    Returns (u, f, gap, nrm, sT, pn, slip, iterations, residual, converged, Jinv, W f of the
    returned iterate).
    """
    m = X.shape[0]
    u = u_start.copy()
    f, jac, gap, nrm, sT, pn, slip, R = _iterate_arrays(m)
    _forces(X, u, bp, V, NR, r, anc, kn, kt, mu, f, jac, gap, nrm, sT, pn, slip)
    rn, r2, Wf = _residual(u, u_free, W, f, R)
    act_prev = gap < 0.0
    n3 = 3 * m
    Jinv = Jinv0
    if rn <= tol and not np.any(act_prev):
        return u, f, gap, nrm, sT, pn, slip, 0, rn, True, Jinv, Wf
    chord = have_jinv and Jinv0.shape[0] == n3
    ut = np.empty((m, 3))  # the line search's trial
    ft, jt, gt, nt, st, pt, slt, Rt = _iterate_arrays(m)
    u2 = np.empty((m, 3))  # the second-order corrected trial
    f2, j2, g2, n2, s2, p2, sl2, R2 = _iterate_arrays(m)
    for it in range(1, max_iter + 1):
        if chord:
            du = -(np.ascontiguousarray(Jinv) @ R.ravel()).reshape(m, 3)
        else:
            # full Newton: a solve costs a third of an inverse; the inverse the next step's
            # chord start needs is formed once, at the converged iterate
            du = _newton_direction(W, jac, gap, R, False)[0]
        step = 1.0 if chord else _kink_step(gap, nrm, du, m)
        step0 = step
        rn_t = rn
        r2_t = r2
        for _ls in range(12):
            rn_t, r2_t, Wf_t = _trial(X, u, du, step, u_free, W, bp, V, NR, r, anc, kn, kt, mu,
                                      ut, ft, jt, gt, nt, st, pt, slt, Rt)
            if chord or r2_t <= (1.0 - 1e-4 * step) * r2 or rn_t <= tol or step < 1e-3:
                break
            if step == step0:
                # Second-order correction (the Maratos effect of a curved constraint): a node
                # sliding round the rounded edge leaves the linearised gap by ~s^2 / 2R for a
                # slide s, which the stiff penalty turns into a large force error, so the full
                # step is rejected and Newton creeps by steps of ~sqrt(2 R |g|) (~10 um). Move
                # each node in contact before and after along its new normal to the gap the
                # linear model predicted, and keep that point if it passes the test.
                corrected = False
                for i in range(m):
                    u2[i, 0] = ut[i, 0]
                    u2[i, 1] = ut[i, 1]
                    u2[i, 2] = ut[i, 2]
                    if gap[i] < 0.0 and gt[i] < 0.0:
                        g_lin = gap[i] + nrm[i, 0] * du[i, 0] + nrm[i, 1] * du[i, 1]
                        dg = g_lin - gt[i]
                        u2[i, 0] += dg * nt[i, 0]
                        u2[i, 1] += dg * nt[i, 1]
                        corrected = True
                if corrected:
                    _forces(X, u2, bp, V, NR, r, anc, kn, kt, mu, f2, j2, g2, n2, s2, p2, sl2)
                    rn2, r22, Wf2 = _residual(u2, u_free, W, f2, R2)
                    if r22 <= (1.0 - 1e-4) * r2 or rn2 <= tol:
                        _take_iterate(ut, ft, jt, gt, nt, st, pt, slt, Rt,
                                      u2, f2, j2, g2, n2, s2, p2, sl2, R2)
                        rn_t, r2_t, Wf_t = rn2, r22, Wf2
                        for i in range(m):
                            for a in range(3):
                                du[i, a] = u2[i, a] - u[i, a]
                        break
            step *= 0.5
        if chord and not (r2_t <= CHORD_CONTRACTION ** 2 * r2 or rn_t <= tol):
            chord = False  # poor contraction: discard this iterate, rebuild the Jacobian
            continue
        _take_iterate(u, f, jac, gap, nrm, sT, pn, slip, R, ut, ft, jt, gt, nt, st, pt, slt, Rt)
        rn = rn_t
        r2 = r2_t
        Wf = Wf_t
        done, act = _converged(du, step, gap, act_prev, rn, tol)
        if done:
            if not chord:
                Jinv = _newton_direction(W, jac, gap, R, True)[1]
            return u, f, gap, nrm, sT, pn, slip, it, rn, True, Jinv, Wf
        act_prev = act
    return u, f, gap, nrm, sT, pn, slip, max_iter, rn, False, Jinv, Wf


@kernel
def _friction_potential(X, u, i, bp, anc, n0, kt, c):
    """Potential (J/m) of node i's tangential spring under the friction cone c: the Huber
    function 1/2 k_t s^2 up to the cone, cone s - cone^2 / 2 k_t beyond, of the stretch s
    = |P_T (x_i - blade - anchor_i)| taken tangential to the normal n0 (2,) frozen at the
    merit's base point (so that its gradient there is the friction law's force even on a
    curved face of the blade)."""
    s0 = X[i, 0] + u[i, 0] - bp[0] - anc[i, 0]
    s1 = X[i, 1] + u[i, 1] - bp[1] - anc[i, 1]
    s2 = u[i, 2] - bp[2] - anc[i, 2]
    sdn = s0 * n0[0] + s1 * n0[1]
    s0 -= sdn * n0[0]
    s1 -= sdn * n0[1]
    sn = np.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    if kt * sn <= c:
        return 0.5 * kt * sn * sn
    return c * sn - c * c / (2.0 * kt)


@kernel
def _merit_change(X, u0, u1, gap0, gap1, nrm0, d0, Winv, dofs, bp, anc, kn, kt, cone):
    """Pi(u1) - Pi(u0) of the merit of :func:`contact_newton_energy`, summed term by term in
    difference form (the merit's changes near a solution are ~1e-10 of its value, below the
    round-off of two separate sums): the tissue's elastic energy 1/2 d^T W^-1 d (d = u -
    u_free on the DOFs ``dofs`` that have compliance, d0 at u0), the normal penalty energy
    1/2 k_n g^2 of the nodes in contact, and each contact node's friction potential
    (:func:`_friction_potential`) under the cone ``cone`` (m,) = mu p_n and with the normal
    ``nrm0`` (m, 2), both frozen at u0."""
    m = u0.shape[0]
    k = dofs.shape[0]
    D = np.empty(k)
    for a in range(k):
        D[a] = u1.ravel()[dofs[a]] - u0.ravel()[dofs[a]]
    WD = Winv @ D
    Wd0 = Winv @ d0
    dE = 0.0
    for a in range(k):
        dE += D[a] * Wd0[a] + 0.5 * D[a] * WD[a]
    for i in range(m):
        g0 = min(gap0[i], 0.0)
        g1 = min(gap1[i], 0.0)
        dE += 0.5 * kn[i] * (g1 - g0) * (g1 + g0)
        c = cone[i]
        if c > 0.0:
            if gap1[i] < 0.0:
                dE += _friction_potential(X, u1, i, bp, anc, nrm0[i], kt[i], c)
            if gap0[i] < 0.0:
                dE -= _friction_potential(X, u0, i, bp, anc, nrm0[i], kt[i], c)
    return dE


@kernel
def contact_newton_energy(X, u_free, W, bp, V, NR, r, anc, kn, kt, mu, tol, max_iter):
    """Newton iteration of the condensed contact problem globalized on a potential instead of
    |R|^2: the fallback of :func:`contact_solve` for steps whose solution has a node at a
    kink of its law (at the tangent point of a rounded blade corner, at the stick/slip
    boundary, entering contact), where the |R|^2 line search stalls with a fixed contact set
    (the full step, linearised on one side of the kink, raises |R| tenfold; backtracking
    creeps).

    The merit is the total potential of the condensed problem (:func:`_merit_change`): exact
    for mu = 0, where R = W (grad Pi) and Armijo backtracking on Pi converges for any
    descent direction; with friction, each iteration's merit freezes the friction cones at
    the iterate (the frozen-pressure friction potential of the return mapping). The
    direction is the Newton step of R (with its kink cut, :func:`_kink_step`); where it is not
    a descent direction of the merit (the friction Jacobian is not symmetric; a rounded
    corner's curvature term makes it indefinite), the Newton step of the merit's own
    symmetric positive semi-definite tangent: normal stiffness k_n n n^T, stick k_t P_T,
    slip (cone / |s_T|) (P_T - h h^T), no curvature. The slope is measured by a difference
    quotient (the friction law is not the exact gradient of its potential on a curved face).
    Starts from u_free; returns what :func:`contact_newton` returns (the inverse iteration
    matrix of the converged set for the next step's chord start)."""
    m = X.shape[0]
    n3 = 3 * m
    nd = 0
    for a in range(n3):
        if W[a, a] > 0.0:
            nd += 1
    dofs = np.empty(nd, dtype=np.int64)
    j = 0
    for a in range(n3):
        if W[a, a] > 0.0:
            dofs[j] = a
            j += 1
    Wr = np.empty((nd, nd))
    for a in range(nd):
        for b in range(nd):
            Wr[a, b] = W[dofs[a], dofs[b]]
    Winv = np.linalg.pinv(Wr)  # (pinv: a pinned node can leave W singular)
    u = u_free.copy()
    f, jac, gap, nrm, sT, pn, slip, R = _iterate_arrays(m)
    _forces(X, u, bp, V, NR, r, anc, kn, kt, mu, f, jac, gap, nrm, sT, pn, slip)
    rn, _, Wf = _residual(u, u_free, W, f, R)
    ut = np.empty((m, 3))
    ft, jt, gt, nt, st, pt, slt, Rt = _iterate_arrays(m)
    fe, je, ge, ne, se, pe, sle, Re = _iterate_arrays(m)
    jac_s = np.zeros((m, 3, 3))
    nv = np.zeros(3)
    act_prev = gap < 0.0
    Jinv = np.zeros((0, 0))
    d0 = np.empty(nd)
    mus = np.empty(m)
    for it in range(1, max_iter + 1):
        cone = _friction_coefficients(X, u, bp, V.shape[0], NR, mu, mus) * pn
        for a in range(nd):
            d0[a] = u.ravel()[dofs[a]] - u_free.ravel()[dofs[a]]
        slope = 0.0
        du = np.zeros((m, 3))
        step = 1.0
        for attempt in range(2):
            if attempt == 0:
                du = _newton_direction(W, jac, gap, R, False)[0]
            else:  # the merit's own tangent (see the docstring)
                for i in range(m):
                    for a in range(3):
                        for b in range(3):
                            jac_s[i, a, b] = 0.0
                    if gap[i] >= 0.0:
                        continue
                    nv[0] = nrm[i, 0]
                    nv[1] = nrm[i, 1]
                    sn = np.sqrt(sT[i, 0] ** 2 + sT[i, 1] ** 2 + sT[i, 2] ** 2)
                    c_t = 0.0
                    if mus[i] > 0.0:
                        c_t = kt[i] if not (slip[i] and sn > 0.0) else cone[i] / sn
                    for a in range(3):
                        for b in range(3):
                            pt_ab = (1.0 if a == b else 0.0) - nv[a] * nv[b]
                            if mus[i] > 0.0 and slip[i] and sn > 0.0:
                                pt_ab -= sT[i, a] * sT[i, b] / (sn * sn)
                            jac_s[i, a, b] = -kn[i] * nv[a] * nv[b] - c_t * pt_ab
                du = _newton_direction(W, jac_s, gap, R, False)[0]
            step = _kink_step(gap, nrm, du, m)
            eps = 1e-6
            _trial(X, u, du, eps, u_free, W, bp, V, NR, r, anc, kn, kt, mu, ut, fe, je, ge, ne,
                   se, pe, sle, Re)
            slope = _merit_change(X, u, ut, gap, ge, nrm, d0, Winv, dofs, bp, anc, kn, kt,
                                  cone) / eps
            if slope < 0.0 or rn <= tol:  # (at a solution the slope is round-off)
                break
        # Armijo backtracking; when no step passes (down to 2^-30 of the first, or the
        # direction is no descent direction of this iteration's merit), the last trial is
        # taken all the same: the merit changes with the frozen cones from one iteration to
        # the next, and only the convergence test below accepts a solution
        for _ls in range(31):
            rn_t, _, Wf_t = _trial(X, u, du, step, u_free, W, bp, V, NR, r, anc, kn, kt, mu,
                                      ut, ft, jt, gt, nt, st, pt, slt, Rt)
            if (rn_t <= tol or _merit_change(X, u, ut, gap, gt, nrm, d0, Winv, dofs, bp, anc,
                                             kn, kt, cone) <= 1e-4 * step * slope):
                break
            step *= 0.5
        _take_iterate(u, f, jac, gap, nrm, sT, pn, slip, R, ut, ft, jt, gt, nt, st, pt, slt, Rt)
        rn, Wf = rn_t, Wf_t
        done, act = _converged(du, step, gap, act_prev, rn, tol)
        if done:
            Jinv = _newton_direction(W, jac, gap, R, True)[1]
            return u, f, gap, nrm, sT, pn, slip, it, rn, True, Jinv, Wf
        act_prev = act
    return u, f, gap, nrm, sT, pn, slip, max_iter, rn, False, Jinv, Wf


@kernel
def candidate_gaps(X, u_ip, nodes, by, bz, V, NR, r):
    """(k,) signed distances of the deformed candidate nodes (indices ``nodes`` into X (N, 2) and
    the in-plane displacement vector u_ip) to the blade at (by, bz)."""
    k = nodes.shape[0]
    out = np.empty(k)
    for i in range(k):
        n = nodes[i]
        out[i] = _sd(X[n, 0] + u_ip[2 * n] - by, X[n, 1] + u_ip[2 * n + 1] - bz, V, NR, r)[0]
    return out


@kernel
def history_update(du, y, q, Kq, a, Gg, gam, cw, Gi):
    """Taylor-Pister-Goudreau update of the nodal internal variables, in place, and its energy.

    du : (n,) displacement increment; y = K_G du; q, Kq : (M, n) internal variables and K_G q.
    a, Gg = G_i gamma_i, gam, cw, Gi : (M,). Returns (viscous dissipation of the step, stored
    Maxwell-spring energy after it), J/m: dissipation = exact branch work - change of its spring
    energy for a strain linear in time within the step.
    """
    M, n = q.shape
    duy = 0.0
    for j in range(n):
        duy += du[j] * y[j]
    visc = 0.0
    stored = 0.0
    for i in range(M):
        duKq = 0.0
        old = 0.0
        new = 0.0
        ai = a[i]
        gi = Gg[i]
        for j in range(n):
            duKq += du[j] * Kq[i, j]
            old += q[i, j] * Kq[i, j]
            qn = ai * q[i, j] + gi * du[j]
            kn = ai * Kq[i, j] + gi * y[j]
            q[i, j] = qn
            Kq[i, j] = kn
            new += qn * kn
        work = gam[i] * duKq + Gi[i] * cw[i] * duy
        visc += work - (new - old) / (2.0 * Gi[i])
        stored += new / (2.0 * Gi[i])
    return visc, stored


@kernel
def csr_matvec(indptr, indices, data, x):
    """y = A x for A in CSR arrays, with the summation order of SciPy's csr_matvec (bit-identical
    results). The indices are read as unsigned: numba then skips its negative-index wraparound
    test, which makes this loop 1.7x faster than SciPy's (and 2x faster than the signed one)."""
    n = indptr.shape[0] - 1
    y = np.empty(n)
    for i in range(n):
        acc = 0.0
        for k in range(np.uint64(indptr[i]), np.uint64(indptr[i + 1])):
            acc += data[k] * x[np.uint64(indices[k])]
        y[i] = acc
    return y


@kernel
def history_step(indptr, indices, data, u_new, u_old, q, Kq, KGu, a, Gg, gam, cw, Gi):
    """The history phase of a step for one block: du = u_new - u_old, y = K_G du (K_G in CSR
    arrays), K_G u += y and :func:`history_update` (q, Kq, KGu updated in place), in one call.
    Returns (du, viscous dissipation, stored Maxwell-spring energy), J/m."""
    n = u_new.shape[0]
    du = np.empty(n)
    for j in range(n):
        du[j] = u_new[j] - u_old[j]
    y = csr_matvec(indptr, indices, data, du)
    for j in range(n):
        KGu[j] += y[j]
    visc, stored = history_update(du, y, q, Kq, a, Gg, gam, cw, Gi)
    return du, visc, stored


@kernel
def gather_compliance(W_ip, W_ap, slots, has_ap):
    """(3m, 3m) node-major (y, z, x) compliance of the nodes in cached ``slots``."""
    m = slots.shape[0]
    W = np.zeros((3 * m, 3 * m))
    for i in range(m):
        si = slots[i]
        for j in range(m):
            sj = slots[j]
            for a in range(2):
                for b in range(2):
                    W[3 * i + a, 3 * j + b] = W_ip[2 * si + a, 2 * sj + b]
            if has_ap:
                W[3 * i + 2, 3 * j + 2] = W_ap[si, sj]
    return W


@kernel
def contact_post(f, gap, nrm, sT, pn, slip, anc, kn, kt, mus):
    """Return mapping and interface energies after convergence; ``mus`` (m,) the nodes'
    Coulomb coefficients (:func:`_friction_coefficient`).

    Returns (new anchors (m, 3), slide length (m,) m, tangential force magnitude (m,) N/m,
    penalty energy (m,) J/m)."""
    m = f.shape[0]
    new = anc.copy()
    fw = np.zeros(m)
    pe = np.zeros(m)
    ftm = np.zeros(m)
    for i in range(m):
        if gap[i] >= 0.0:
            continue
        sn = np.sqrt(sT[i, 0] ** 2 + sT[i, 1] ** 2 + sT[i, 2] ** 2)
        if slip[i] and sn > 0.0:
            keep = (mus[i] * pn[i] / kt[i]) / sn
            ln = 0.0
            for a in range(3):
                sh = sT[i, a] * (1.0 - keep)
                new[i, a] += sh
                ln += sh * sh
            fw[i] = np.sqrt(ln)
        ft2 = 0.0
        for a in range(3):
            na = nrm[i, a] if a < 2 else 0.0
            d = f[i, a] - pn[i] * na
            ft2 += d * d
        ftm[i] = np.sqrt(ft2)
        pe[i] = 0.5 * kn[i] * gap[i] * gap[i] + (0.5 * ft2 / kt[i] if kt[i] > 0 else 0.0)
    return new, fw, ftm, pe


@kernel
def contact_solve(X, u_free, u_start, warm, W, bp, V, NR, r, anc, kn, kt, mu, tol, max_iter,
                  Jinv0, have_jinv):
    """:func:`contact_newton` with the fallbacks of :func:`envs.tissue.contact.solve_contact`,
    then :func:`contact_post`, in one compiled call (the Python wrapper cost ~30 us a step).

    ``warm``: u_start is a warm start (u_free + W f_previous), not u_free itself. If the
    (warm-started or chord-started) iteration does not converge it is restarted cold from u_free
    (2 x max_iter): a warm start can cycle, a node at the edge of the contact zone flipping in
    and out. If that fails too, the Newton iteration globalized on the problem's potential
    (:func:`contact_newton_energy`, 4 x max_iter): where a node sits at a kink of its law the
    |R|^2 line search stalls. If that fails too, penalty continuation: k x 1e-4, 1e-3, ..., 1,
    each from the previous solution (a softer penalty is nearly linear; robust for a deep first contact of a
    rounded edge between two nodes, where plain Newton cycles between them).

    Returns (u, f, gap, nrm, sT, pn, slip, iterations, residual, converged, Jinv, new anchors,
    slide, |f_T|, penalty energy, active, friction work, W f); the six after Jinv are only
    meaningful when converged."""
    u, f, gap, nrm, sT, pn, slip, it, rn, ok, Jinv, Wf = contact_newton(
        X, u_free, u_start, W, bp, V, NR, r, anc, kn, kt, mu, tol, max_iter, Jinv0, have_jinv)
    if not ok and (warm or have_jinv):
        it0 = it
        u, f, gap, nrm, sT, pn, slip, it, rn, ok, Jinv, Wf = contact_newton(
            X, u_free, u_free, W, bp, V, NR, r, anc, kn, kt, mu, tol, 2 * max_iter,
            np.zeros((0, 0)), False)
        it += it0
    if not ok:
        it0 = it
        u, f, gap, nrm, sT, pn, slip, it, rn, ok, Jinv, Wf = contact_newton_energy(
            X, u_free, W, bp, V, NR, r, anc, kn, kt, mu, tol, 4 * max_iter)
        it += it0
    if not ok:
        u_c = u_free
        total = it
        for scale in (1e-4, 1e-3, 1e-2, 1e-1, 1.0):
            u_c, f, gap, nrm, sT, pn, slip, it, rn, ok, Jinv, Wf = contact_newton(
                X, u_free, u_c, W, bp, V, NR, r, anc, scale * kn, scale * kt, mu, tol,
                2 * max_iter, np.zeros((0, 0)), False)
            total += it
            if not ok:
                break
        u = u_c
        it = total
    mus = _friction_coefficients(X, u, bp, V.shape[0], NR, mu, np.empty(u.shape[0]))
    new_anchor, slide, ftm, pen = contact_post(f, gap, nrm, sT, pn, slip, anc, kn, kt, mus)
    active = gap < 0.0
    fw = mus * pn * slide
    return (u, f, gap, nrm, sT, pn, slip, it, rn, ok, Jinv, new_anchor, slide, ftm, pen, active,
            fw, Wf)


@kernel
def contact_summary(S, act, f, X, u_ip, u_ap, blade, bone_node, trib, f_ip, f_ap, has_ap):
    """Scatter the active nodal contact forces into f_ip / f_ap (in place) and sum them.

    Returns (f_tissue (3,), f_bone (3,), moment on the blade about its pose point (3,) in the
    (x, y, z) order, contact length, number of contact nodes, bone contact flag); forces on the
    body in the (y, z, x) order, per unit length."""
    ft = np.zeros(3)
    fb = np.zeros(3)
    mom = np.zeros(3)
    length = 0.0
    n = 0
    bone = False
    for i in range(S.shape[0]):
        if not act[i]:
            continue
        k = S[i]
        n += 1
        f_ip[2 * k] = f[i, 0]
        f_ip[2 * k + 1] = f[i, 1]
        if has_ap:
            f_ap[k] = f[i, 2]
        if bone_node[k]:
            bone = True
            for a in range(3):
                fb[a] += f[i, a]
        else:
            for a in range(3):
                ft[a] += f[i, a]
        length += trib[k]
        ry = X[k, 0] + u_ip[2 * k] - blade[0]
        rz = X[k, 1] + u_ip[2 * k + 1] - blade[1]
        Fy, Fz, Fx = -f[i, 0], -f[i, 1], -f[i, 2]
        mom[0] += ry * Fz - rz * Fy
        mom[1] += rz * Fx
        mom[2] -= ry * Fx
    return ft, fb, mom, length, n, bone


@kernel
def blade_work(prev_nodes, f_prev, cur_nodes, f_cur, X, u_old, u_new, u_free, ux_old, ux_new,
               b_old, b_new, V, NR, r, n_nodes, spring_fric, anchor_old):
    """Work of the blade on the body over one step, J/m: trapezoid of each node's contact force
    on the blade travel, restricted to the part of the step in contact for nodes that touch or
    leave during it (touching: until it touches, the node follows its contact-free path, so the
    fraction comes from a linear interpolation of the gap between its start and its contact-
    free end; leaving: the fraction of the blade's in-plane travel that the node followed while
    unloading).

    prev_nodes / f_prev (k, 3) and cur_nodes / f_cur (m, 3): contact nodes and their forces on
    the body (y, z, x) at the start and end of the step; u_old / u_new in-plane displacements,
    u_free the contact-free prediction of the step; spring_fric (N,): for a node in contact
    at both ends, the change of its penalty-spring energy plus its friction dissipation in the
    step (the work of the contact law on the relative motion, exact for the return mapping), so
    that its blade work is that plus the trapezoid of its force on the node's own displacement
    (exact for the linear body even when the friction force reverses inside the step, where a
    trapezoid on the blade travel is not);
    b_old / b_new blade (y, z, x); ux_old / ux_new the u_x vectors (zeros without slicing);
    anchor_old (N, 3) the anchors after the previous step: the gaps and normals here are the
    contact law's (:func:`_sd_entry`, with a node's anchor, or for a touching node its start
    relative to the blade, as entry point).
    Returns (work, friction dissipated by the nodes that left contact), J/m."""
    fric = 0.0
    db0 = b_new[0] - b_old[0]
    db1 = b_new[1] - b_old[1]
    db2 = b_new[2] - b_old[2]
    slot = np.full(n_nodes, -1, dtype=np.int64)
    for i in range(prev_nodes.shape[0]):
        slot[prev_nodes[i]] = i
    seen = np.zeros(prev_nodes.shape[0], dtype=np.bool_)
    w = 0.0
    held = db0 == 0.0 and db1 == 0.0 and db2 == 0.0  # a held blade does no work, exactly
    for j in range(cur_nodes.shape[0]):
        k = cur_nodes[j]
        fj = f_cur[j, 0] * db0 + f_cur[j, 1] * db1 + f_cur[j, 2] * db2
        i = slot[k]
        if i >= 0:
            seen[i] = True
            d0 = u_new[2 * k] - u_old[2 * k]
            d1 = u_new[2 * k + 1] - u_old[2 * k + 1]
            d2 = ux_new[k] - ux_old[k]
            if not held:
                w += 0.5 * ((f_cur[j, 0] + f_prev[i, 0]) * d0 + (f_cur[j, 1] + f_prev[i, 1]) * d1
                            + (f_cur[j, 2] + f_prev[i, 2]) * d2) + spring_fric[k]
        else:
            y0 = X[k, 0] + u_old[2 * k] - b_old[0]
            z0 = X[k, 1] + u_old[2 * k + 1] - b_old[1]
            g0 = _sd(y0, z0, V, NR, r)[0]
            g1 = _sd_entry(X[k, 0] + u_free[2 * k] - b_new[0],
                           X[k, 1] + u_free[2 * k + 1] - b_new[1], y0, z0, True, V, NR, r)[0]
            theta = 1.0
            if g0 > 0.0 and g1 < 0.0:
                theta = g1 / (g1 - g0)
            w += 0.5 * fj * theta
    for i in range(prev_nodes.shape[0]):
        if seen[i]:
            continue
        k = prev_nodes[i]
        fi = f_prev[i, 0] * db0 + f_prev[i, 1] * db1 + f_prev[i, 2] * db2
        # a node that leaves contact followed the blade while unloading: the part of the step in
        # contact is the fraction of the blade's in-plane travel that the node followed
        b2 = db0 * db0 + db1 * db1
        theta = 1.0
        if b2 > 0.0:
            follow = ((u_new[2 * k] - u_old[2 * k]) * db0
                      + (u_new[2 * k + 1] - u_old[2 * k + 1]) * db1) / b2
            theta = min(1.0, max(0.0, follow))
        w += 0.5 * fi * theta
        # friction while still in contact: trapezoid of |f_T| (falling to 0) over the slip
        g0, ny, nz, kap = _sd_entry(X[k, 0] + u_old[2 * k] - b_old[0],
                                    X[k, 1] + u_old[2 * k + 1] - b_old[1], anchor_old[k, 0],
                                    anchor_old[k, 1], True, V, NR, r)
        fn = f_prev[i, 0] * ny + f_prev[i, 1] * nz
        t0 = f_prev[i, 0] - fn * ny
        t1 = f_prev[i, 1] - fn * nz
        t2 = f_prev[i, 2]
        ftm = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        r0 = (u_new[2 * k] - u_old[2 * k]) - db0
        r1 = (u_new[2 * k + 1] - u_old[2 * k + 1]) - db1
        r2 = (ux_new[k] - ux_old[k]) - db2
        rn = r0 * ny + r1 * nz
        r0 -= rn * ny
        r1 -= rn * nz
        fric += 0.5 * ftm * theta * np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    return w, fric


@kernel
def _same_nodes(a, b):
    """Whether the node lists a and b are equal (np.array_equal costs ~15 us from Python)."""
    if a.shape[0] != b.shape[0]:
        return False
    for i in range(a.shape[0]):
        if a[i] != b[i]:
            return False
    return True


@kernel
def contact_select(X, u_ip, cand, by, bz, V, NR, r, margin):
    """((k,) bool: the candidates ``cand`` (k,) whose deformed position (reference X (N, 2)
    plus the in-plane displacement vector u_ip) lies closer than ``margin`` (m) to the blade
    at (by, bz), or inside it: the nodes the contact solve starts with; whether none of them
    touches the blade (every gap >= 0))."""
    g = candidate_gaps(X, u_ip, cand, by, bz, V, NR, r)
    clear = True
    for i in range(g.shape[0]):
        if g[i] < 0.0:
            clear = False
    return g < margin, clear


@kernel
def contact_set(cand, sel, slot):
    """The selected candidates S = cand[sel] (m,), their slots in the cached compliance (slot:
    (N,) node -> slot, -1 when its columns are not computed yet) and whether any is missing."""
    m = 0
    for i in range(cand.shape[0]):
        if sel[i]:
            m += 1
    S = np.empty(m, dtype=np.int64)
    slots = np.empty(m, dtype=np.int64)
    missing = False
    j = 0
    for i in range(cand.shape[0]):
        if sel[i]:
            S[j] = cand[i]
            slots[j] = slot[cand[i]]
            if slots[j] < 0:
                missing = True
            j += 1
    return S, slots, missing


@kernel
def contact_gather(S, slots, X, u_ip, u_ap, u_ip_old, u_ap_old, W_ip, W_ap, anchor, blade_old,
                   fc_ip_old, fc_ap_old, has_ap, kn, kt, W_nodes, W_prev, jinv_nodes, Wf_f,
                   Wf_prev):
    """Inputs of the condensed contact solve for the selected candidate nodes ``S`` (m,).

    slots : (m,) their slots in the cached compliance W_ip (2s, 2s) / W_ap (s, s). X : (N, 2)
    reference coordinates. u_ip / u_ap : contact-free predictions; u_ip_old / u_ap_old, blade_old
    (y, z, x) and fc_ip_old / fc_ap_old : displacements, blade and contact forces (N/m) of the
    previous step. anchor : (N, 3) stick anchors relative to the blade, NaN for a node not in
    contact (its anchor is then its previous position relative to the previous blade).
    kn, kt : (N,) nodal penalty stiffnesses. W_prev : the condensed compliance last gathered
    from this factor, for the nodes W_nodes: reused as is when S is the same set (steady
    pressing and sliding), since the cached columns of a node never change. jinv_nodes : the
    nodes of the previous step's inverse iteration matrix. Wf_prev = W_prev Wf_f (3m,), the last
    product of the previous contact iteration: the warm start reuses it when the previous forces
    are Wf_f (the same product, so the same numbers).
    Returns (W (3m, 3m), Xs (m, 2), u_free (m, 3), anchors (m, 3), u_start (m, 3) =
    u_free + W f_previous, warm: any previous force on these nodes, kn (m,), kt (m,), whether
    S is jinv_nodes (its chord start applies)), node-major (y, z, x)."""
    m = S.shape[0]
    same_W = _same_nodes(S, W_nodes)
    if same_W:
        W = W_prev
    else:
        W = gather_compliance(W_ip, W_ap, slots, has_ap)
    Xs = np.empty((m, 2))
    Uf = np.zeros((m, 3))
    anc = np.empty((m, 3))
    kS = np.empty(m)
    tS = np.empty(m)
    fp = np.zeros(3 * m)
    warm = False
    for i in range(m):
        k = S[i]
        kS[i] = kn[k]
        tS[i] = kt[k]
        Xs[i, 0] = X[k, 0]
        Xs[i, 1] = X[k, 1]
        Uf[i, 0] = u_ip[2 * k]
        Uf[i, 1] = u_ip[2 * k + 1]
        if has_ap:
            Uf[i, 2] = u_ap[k]
        if np.isnan(anchor[k, 0]):
            anc[i, 0] = (u_ip_old[2 * k] + X[k, 0]) - blade_old[0]
            anc[i, 1] = (u_ip_old[2 * k + 1] + X[k, 1]) - blade_old[1]
            anc[i, 2] = (u_ap_old[k] if has_ap else 0.0) - blade_old[2]
        else:
            for a in range(3):
                anc[i, a] = anchor[k, a]
        fp[3 * i] = fc_ip_old[2 * k]
        fp[3 * i + 1] = fc_ip_old[2 * k + 1]
        if has_ap:
            fp[3 * i + 2] = fc_ap_old[k]
        for a in range(3):
            if fp[3 * i + a] != 0.0:
                warm = True
    u0 = Uf.copy()
    if warm:
        reuse = same_W and Wf_f.shape[0] == 3 * m
        if reuse:
            for a in range(3 * m):
                if fp[a] != Wf_f[a]:
                    reuse = False
                    break
        Wf = Wf_prev if reuse else W @ fp
        for i in range(m):
            for a in range(3):
                u0[i, a] += Wf[3 * i + a]
    return W, Xs, Uf, anc, u0, warm, kS, tS, _same_nodes(S, jinv_nodes)


@kernel
def contact_scatter(u_ip, u_ap, f, slots, cols_ip, cols_ap, free_ip, free_ap, has_ap, cand, sel,
                    X, by, bz, V, NR, r):
    """Apply the contact forces f (m, 3) (y, z, x; N/m) of the nodes in ``slots`` to all DOFs
    through the cached compliance columns cols_ip (n_free_ip, 2s) / cols_ap (n_free_ap, s), and
    screen the other candidates ``cand`` (k,) (``sel`` (k,) marks those already in the solve)
    against the blade at (by, bz).

    Returns (u_ip + K^-1 f_ip, u_ap + K^-1 f_ap, (k,) bool: unselected candidates now penetrating,
    whether there is any)."""
    m = slots.shape[0]
    nc = cols_ip.shape[1]
    full = nc <= 16 * m  # a product with all cached columns avoids copying a column subset
    u_ip_c = u_ip.copy()
    if full:
        fy = np.zeros(nc)
        for i in range(m):  # (+=: a node may appear twice, with a contact and a tie force)
            fy[2 * slots[i]] += f[i, 0]
            fy[2 * slots[i] + 1] += f[i, 1]
        y = cols_ip @ fy
    else:  # many cached nodes far from the blade: use the subset
        s2 = np.empty(2 * m, dtype=np.int64)
        f2 = np.empty(2 * m)
        for i in range(m):
            s2[2 * i] = 2 * slots[i]
            s2[2 * i + 1] = 2 * slots[i] + 1
            f2[2 * i] = f[i, 0]
            f2[2 * i + 1] = f[i, 1]
        y = np.ascontiguousarray(cols_ip[:, s2]) @ f2
    for j in range(free_ip.shape[0]):
        u_ip_c[free_ip[j]] += y[j]
    u_ap_c = u_ap.copy()
    ap_load = False
    if has_ap:
        for i in range(m):
            if f[i, 2] != 0.0:
                ap_load = True
    if ap_load:  # (no x force, e.g. pressing: K^-1 f_x = 0 exactly, skip the product)
        fx = np.zeros(cols_ap.shape[1])
        for i in range(m):
            fx[slots[i]] += f[i, 2]
        if full:
            ya = cols_ap @ fx
        else:
            ya = np.ascontiguousarray(cols_ap[:, slots]) @ np.ascontiguousarray(f[:, 2])
        for j in range(free_ap.shape[0]):
            u_ap_c[free_ap[j]] += ya[j]
    k = cand.shape[0]
    bad = np.zeros(k, dtype=np.bool_)
    any_bad = False
    for i in range(k):
        if sel[i]:
            continue
        n = cand[i]
        g = _sd(X[n, 0] + u_ip_c[2 * n] - by, X[n, 1] + u_ip_c[2 * n + 1] - bz, V, NR, r)[0]
        if g < 0.0:
            bad[i] = True
            any_bad = True
    return u_ip_c, u_ap_c, bad, any_bad


@kernel
def contact_account(S, act, f, pen, ft, slide, anc_S, X, u_ip_old, u_ip, u_ip_free, u_ap_old,
                    u_ap, b_old, b_new, anchor_old, fc_ip_old, fc_ap_old, ft_prev, pen_prev,
                    bone_node, trib, V, NR, r, has_ap):
    """Book-keeping of a converged contact step for the solved nodes ``S`` (m,) (empty: none).

    act (m,) in contact; f (m, 3) forces on the body (y, z, x), N/m; pen (m,) penalty energy,
    J/m; ft (m,) |f_T|, N/m; slide (m,) anchor slide, m; anc_S (m, 3) new anchors. The previous
    step's state: u_ip_old / u_ap_old, b_old, anchor_old (N, 3) (NaN: not in contact),
    fc_ip_old / fc_ap_old, ft_prev (N,), pen_prev (N,) penalty energy per node. u_ip / u_ap /
    b_new: the new state; u_ip_free: the step's contact-free in-plane prediction.

    Returns (f_ip, f_ap nodal contact force vectors, new anchors (N, 3), |f_T| (N,), f_tissue (3,),
    f_bone (3,), moment (3,) (x, y, z), contact length m, contact nodes, bone contact, penalty
    energy J/m, friction work J/m, blade work J/m, penalty energy per node (N,) J/m)."""
    N = anchor_old.shape[0]
    f_ip = np.zeros(u_ip.shape[0])
    f_ap = np.zeros(u_ap.shape[0])
    new_anchor = np.full((N, 3), np.nan)
    ft_new = np.zeros(N)
    pen_new = np.zeros(N)
    spring_fric = np.zeros(N)
    f_t, f_b, mom, length, n_c, bone = contact_summary(S, act, f, X, u_ip, u_ap, b_new,
                                                       bone_node, trib, f_ip, f_ap, has_ap)
    pen_e = 0.0
    fric = 0.0
    if n_c > 0:
        for i in range(S.shape[0]):
            pen_e += pen[i]
            # trapezoid in time of |f_T| over the slide (consistent with the blade work)
            d_fric = 0.5 * (ft_prev[S[i]] + ft[i]) * slide[i]
            fric += d_fric
            if act[i]:
                k = S[i]
                ft_new[k] = ft[i]
                pen_new[k] = pen[i]
                if not np.isnan(anchor_old[k, 0]):
                    spring_fric[k] = pen[i] - pen_prev[k] + d_fric
                for a in range(3):
                    new_anchor[k, a] = anc_S[i, a]
    n_prev = 0
    n_cur = 0
    for k in range(N):
        if not np.isnan(anchor_old[k, 0]):
            n_prev += 1
        if not np.isnan(new_anchor[k, 0]):
            n_cur += 1
    w = 0.0
    if n_prev or n_cur:
        prev_nodes = np.empty(n_prev, dtype=np.int64)
        cur_nodes = np.empty(n_cur, dtype=np.int64)
        fp = np.zeros((n_prev, 3))
        fc = np.zeros((n_cur, 3))
        ip_ = 0
        ic = 0
        for k in range(N):
            if not np.isnan(anchor_old[k, 0]):
                prev_nodes[ip_] = k
                fp[ip_, 0] = fc_ip_old[2 * k]
                fp[ip_, 1] = fc_ip_old[2 * k + 1]
                if has_ap:
                    fp[ip_, 2] = fc_ap_old[k]
                ip_ += 1
            if not np.isnan(new_anchor[k, 0]):
                cur_nodes[ic] = k
                fc[ic, 0] = f_ip[2 * k]
                fc[ic, 1] = f_ip[2 * k + 1]
                if has_ap:
                    fc[ic, 2] = f_ap[k]
                ic += 1
        if has_ap:
            w, lost = blade_work(prev_nodes, fp, cur_nodes, fc, X, u_ip_old, u_ip, u_ip_free,
                                 u_ap_old, u_ap, b_old, b_new, V, NR, r, N, spring_fric,
                                 anchor_old)
        else:
            zx = np.zeros(N)
            w, lost = blade_work(prev_nodes, fp, cur_nodes, fc, X, u_ip_old, u_ip, u_ip_free,
                                 zx, zx, b_old, b_new, V, NR, r, N, spring_fric,
                                 anchor_old)
        fric += lost
    return (f_ip, f_ap, new_anchor, ft_new, f_t, f_b, mom, length, n_c, bone, pen_e, fric, w,
            pen_new)


@kernel
def contact_phase(sel, attempt, cand, slot, X, u_ip, u_ap, u_ip_old, u_ap_old, W_ip, W_ap,
                  cols_ip, cols_ap, free_ip, free_ap, anchor, blade_old, blade_new, fc_ip_old,
                  fc_ap_old, ft_prev, kn, kt, bone_node, trib, V, NR, r, mu, tol, max_iter,
                  has_ap, W_nodes, W_prev, jinv_nodes, jinv, Wf_f, Wf_prev, pin_slots, pin_Sinv,
                  pen_prev):
    """The contact phase of a step in one compiled call: for the selected candidates (``sel``
    (k,) over ``cand``, from :func:`contact_select`) :func:`contact_set`, :func:`contact_gather`,
    :func:`contact_solve` and :func:`contact_scatter`, enlarging the set while other candidates
    penetrate (at most 6 attempts, ``attempt`` of them done), then :func:`contact_account`.
    Between these only the arrays the step keeps cross into Python (each returned array costs
    ~1 us there).

    slot (N,) node -> slot of its cached compliance columns (-1: not computed). W_nodes / W_prev
    and jinv_nodes / jinv: the gathered compliance and the inverse iteration matrix of the
    previous solve (reused for the same set); Wf_prev = W_prev Wf_f, the last product of that
    solve (see :func:`contact_gather`). pin_slots (k,) / pin_Sinv (k, k): the cached slots of
    nodes held at u_y = 0 by releasable pins (a cut model's uncut plane, envs.tissue.pins) and
    the inverse of their system S = W_yy; with pins, the set is solved with the compliance of
    the pinned body, W - D^T S^-1 D (D: the pins' y rows of the compliance at the set), and the
    pin forces the contact forces cause are applied with them (u_ip / u_ap must already hold
    the pins of the contact-free prediction). The other arguments are those of the kernels.

    Returns (status, attempt, sel, S, u_ip, u_ap with the contact forces applied, account
    (the tuple of :func:`contact_account`), Newton iterations, jinv of the solve, W, W_nodes,
    Wf_f, Wf_prev for the next step, the last iterate u, f, gap, residual, and the pin forces
    (k,) the contact forces caused, N/m). status 0: done
    (S may be empty: no contact); 1: the columns of some node of S are missing (compute them and
    call again with the returned sel and attempt); 2: the contact iteration did not converge
    (the iterate is returned); 3: the set did not settle in 6 attempts. For status != 0 the
    account is that of no contact."""
    status = 3
    S = np.zeros(0, dtype=np.int64)
    m0 = np.zeros(0)
    u = np.zeros((0, 3))
    f = np.zeros((0, 3))
    gap = m0
    act = np.zeros(0, dtype=np.bool_)
    pen = m0
    ftm = m0
    slide = m0
    anc_new = np.zeros((0, 3))
    jinv_out = np.zeros((0, 0))
    rn = 0.0
    it = 0
    u_ip_c = u_ip
    u_ap_c = u_ap
    k_pin = pin_slots.shape[0]
    lam = np.zeros(k_pin)
    while attempt < 6:
        S, slots, missing = contact_set(cand, sel, slot)
        if S.shape[0] == 0:
            status = 0
            break
        if missing:
            status = 1
            break
        W, Xs, Uf, anc, u0, warm, kS, tS, same = contact_gather(
            S, slots, X, u_ip, u_ap, u_ip_old, u_ap_old, W_ip, W_ap, anchor, blade_old,
            fc_ip_old, fc_ap_old, has_ap, kn, kt, W_nodes, W_prev, jinv_nodes, Wf_f, Wf_prev)
        W_nodes = S
        W_prev = W
        m = S.shape[0]
        SiD = np.zeros((k_pin, 3 * m))
        if k_pin:
            D = np.zeros((k_pin, 3 * m))
            for p in range(k_pin):
                for i in range(m):
                    for a in range(2):
                        D[p, 3 * i + a] = W_ip[2 * pin_slots[p], 2 * slots[i] + a]
            SiD = pin_Sinv @ D
            W = W - D.T @ SiD
            if warm:  # the warm start with the pinned body's compliance
                fp = np.zeros(3 * m)
                for i in range(m):
                    fp[3 * i] = fc_ip_old[2 * S[i]]
                    fp[3 * i + 1] = fc_ip_old[2 * S[i] + 1]
                    if has_ap:
                        fp[3 * i + 2] = fc_ap_old[S[i]]
                u0 = Uf + (W @ fp).reshape(m, 3)
        have = same and jinv.shape[0] == 3 * m
        (u, f, gap, nrm, sT, pn, slip, it, rn, ok, jinv_out, anc_new, slide, ftm, pen, act,
         fw, Wf) = contact_solve(Xs, Uf, u0, warm, W, blade_new, V, NR, r, anc, kS, tS, mu, tol,
                                 max_iter, jinv if have else np.zeros((0, 0)), have)
        Wf_f = f.ravel().copy()
        Wf_prev = Wf
        if not ok:
            status = 2
            break
        if k_pin:
            lam = -(SiD @ f.ravel())
            f_all = np.zeros((m + k_pin, 3))
            f_all[:m] = f
            f_all[m:, 0] = lam
            s_all = np.concatenate((slots, pin_slots))
        else:
            f_all = f
            s_all = slots
        u_ip_c, u_ap_c, bad, any_bad = contact_scatter(
            u_ip, u_ap, f_all, s_all, cols_ip, cols_ap, free_ip, free_ap, has_ap, cand, sel, X,
            blade_new[0], blade_new[1], V, NR, r)
        if any_bad:  # other candidates now penetrate: enlarge the set and redo
            sel = sel | bad
            attempt += 1
            continue
        status = 0
        break
    if status == 0:
        acc = contact_account(S, act, f, pen, ftm, slide, anc_new, X, u_ip_old, u_ip_c, u_ip,
                              u_ap_old, u_ap_c, blade_old, blade_new, anchor, fc_ip_old, fc_ap_old,
                              ft_prev, pen_prev, bone_node, trib, V, NR, r, has_ap)
    else:
        e = np.zeros(0, dtype=np.int64)
        acc = contact_account(e, np.zeros(0, dtype=np.bool_), np.zeros((0, 3)), m0, m0, m0,
                              np.zeros((0, 3)), X, u_ip_old, u_ip, u_ip, u_ap_old, u_ap, blade_old,
                              blade_new, anchor, fc_ip_old, fc_ap_old, ft_prev, pen_prev,
                              bone_node, trib, V, NR, r, has_ap)
    return (status, attempt, sel, S, u_ip_c, u_ap_c, acc, it, jinv_out, W_prev, W_nodes, Wf_f,
            Wf_prev, u, f, gap, rn, lam)


@kernel
def history_rhs(aKq, KGu, sumGg, dofs):
    """(k,) right-hand side -r_hist[dofs] of the contact-free prediction, with the history force
    r_hist = sum_i a_i K_G q_i - (sum_i G_i gamma_i) K_G u (N/m); aKq = a @ Kq (n,) (the sum
    over modes, left to NumPy/BLAS), KGu (n,), dofs (k,) the free DOFs in the factor's
    elimination order."""
    k = dofs.shape[0]
    out = np.empty(k)
    for j in range(k):
        d = dofs[j]
        out[j] = -(aKq[d] - sumGg * KGu[d])
    return out


@kernel(fastmath={"contract"})
def band_solve_many(c, B):
    """X (n, k) with L L^T X = B for B (n, k) (row-major, in the factor's elimination order) and
    L in LAPACK lower band storage c (w + 1, n), c[d, j] = L[j + d, j].

    The column-oriented (axpy) sweeps of dtbsv, done for all k right-hand sides at once: each
    update is a contiguous row of k values, so one pass over the factor serves them all (3-4x
    faster than 90 dtbsv pairs: the compliance columns of the ~45 nodes a punch touches at once).
    Only FMA contraction is allowed (no reassociation): x - l y is then rounded once, as in
    OpenBLAS's daxpy, so the columns are bit-identical to those of per-column dtbsv sweeps."""
    w1, n = c.shape
    w = w1 - 1
    k = B.shape[1]
    X = B.copy()
    for j in range(n):  # forward: L y = b
        d0 = c[0, j]
        for q in range(k):
            X[j, q] /= d0
        for d in range(1, min(w, n - 1 - j) + 1):
            lv = c[d, j]
            for q in range(k):
                X[j + d, q] -= lv * X[j, q]
    for j in range(n - 1, -1, -1):  # backward: L^T x = y, L[j, j - d] = c[d, j - d]
        d0 = c[0, j]
        for q in range(k):
            X[j, q] /= d0
        for d in range(1, min(w, j) + 1):
            lv = c[d, j - d]
            for q in range(k):
                X[j - d, q] -= lv * X[j, q]
    return X


@kernel
def _add_strain(eps, epq, B, dm, u, q, e, ng):
    """eps += mean over the Gauss points of B[e] u[dm[e]]; epq the same with the summed
    history q (n_modes, n) (no modes: untouched)."""
    nq = q.shape[0]
    for j in range(dm.shape[1]):
        d = dm[e, j]
        uj = u[d]
        qj = 0.0
        for k in range(nq):
            qj += q[k, d]
        for g in range(ng):
            for i in range(6):
                eps[i] += B[e, g, i, j] * uj / ng
                if nq:
                    epq[i] += B[e, g, i, j] * qj / ng


@kernel
def max_element_tresca(elements, B_ip, B_ap, dm_ip, dm_ap, u_ip, u_ap, q_ip, q_ap, bone, active,
                       K, G, K_bone, G_bone):
    """The largest Tresca stress (sigma_max - sigma_min) / 2 (Pa) of the element-mean Cauchy
    stress over ``elements`` (k,): TissueModel.tresca(elements).max() in one compiled pass, for
    the release check of every step (the NumPy path costs ~0.3 ms a call).

    B_ip (E, 4, 6, 9) / B_ap (E, 4, 6, 4) strain-displacement matrices (Voigt [xx, yy, zz, yz,
    xz, xy], engineering shears), dm_ip / dm_ap their DOF maps, u_ip / u_ap displacements (m;
    u_ap empty: no antiplane DOFs), q_ip / q_ap (n_modes, n) Prony history (summed over the
    modes; tissue only), bone / active (E,) flags, K, G (Pa) the tissue's bulk and long-term
    shear moduli, K_bone / G_bone the bone's. sigma = K tr(eps) m + G D_G eps + D_G eps_q.
    The principal stresses follow the trigonometric solution of analytics.stress:
    sigma_1 - sigma_3 = 2 sqrt(3) p sin(phi + pi/3), p = sqrt(J2 / 3)."""
    best = 0.0
    ng = B_ip.shape[1]
    eps = np.zeros(6)
    epq = np.zeros(6)
    sig = np.zeros(6)
    for e in elements:
        if not active[e]:
            continue
        eps[:] = 0.0
        epq[:] = 0.0
        _add_strain(eps, epq, B_ip, dm_ip, u_ip, q_ip, e, ng)
        if u_ap.shape[0]:
            _add_strain(eps, epq, B_ap, dm_ap, u_ap, q_ap, e, ng)
        Kc, Gc = (K_bone, G_bone) if bone[e] else (K, G)
        th = eps[0] + eps[1] + eps[2]
        tq = epq[0] + epq[1] + epq[2]
        for i in range(6):
            dev = 2.0 * (eps[i] - th / 3.0) if i < 3 else eps[i]
            sig[i] = Gc * dev + (Kc * th if i < 3 else 0.0)
            if not bone[e]:
                sig[i] += 2.0 * (epq[i] - tq / 3.0) if i < 3 else epq[i]
        mean = (sig[0] + sig[1] + sig[2]) / 3.0
        dxx, dyy, dzz = sig[0] - mean, sig[1] - mean, sig[2] - mean
        syz, sxz, sxy = sig[3], sig[4], sig[5]
        p = np.sqrt((dxx ** 2 + dyy ** 2 + dzz ** 2 + 2.0 * (syz ** 2 + sxz ** 2 + sxy ** 2)) / 6.0)
        if p == 0.0:
            continue
        bxx, byy, bzz = dxx / p, dyy / p, dzz / p
        byz, bxz, bxy = syz / p, sxz / p, sxy / p
        det_b = (bxx * (byy * bzz - byz ** 2) - bxy * (bxy * bzz - byz * bxz)
                 + bxz * (bxy * byz - byy * bxz))
        rr = min(1.0, max(-1.0, 0.5 * det_b))
        phi = np.arccos(rr) / 3.0
        tr = np.sqrt(3.0) * p * np.sin(phi + np.pi / 3.0)
        if tr > best:
            best = tr
    return best


@kernel
def contact_jump(S, u, gap, anchor, u_ip, u_ap, has_ap):
    """Largest displacement change (m) in a step of the solved nodes S (m,) that were in contact
    before (anchor not NaN) and still are (gap < 0): max |u - u_old| over them, u (m, 3) the new
    (y, z, x) displacements, u_ip / u_ap the old ones; 0 when there is none."""
    out = 0.0
    for i in range(S.shape[0]):
        k = S[i]
        if gap[i] >= 0.0 or np.isnan(anchor[k, 0]):
            continue
        d = max(abs(u[i, 0] - u_ip[2 * k]), abs(u[i, 1] - u_ip[2 * k + 1]))
        if has_ap:
            d = max(d, abs(u[i, 2] - u_ap[k]))
        else:
            d = max(d, abs(u[i, 2]))
        out = max(out, d)
    return out
