"""The solution phases of one FE step in one compiled call.

A step of :class:`envs.tissue.model.TissueModel` is, after the factor of K(dt) is found: the
contact-free prediction u_free = K^-1 (-r_hist) per block, the pins of the uncut plane applied
to it (envs.tissue.pins), the contact screen and the condensed contact solve
(:func:`envs.tissue.kernels.contact_phase`), the solution-branch jump check of a cut, and the
history update of the Prony internal variables. Each of these is a compiled kernel; called one
by one from Python their glue cost about as much as their arithmetic on the small meshes of an
RL scene, so :func:`solve_step` runs them in sequence in one call. The model keeps the parts
that need Python: the factor cache, new compliance columns (status 1: call again with
``resume``), the pin systems, errors and the energy account.

The prediction is computed here for banded factors (BLAS dtbsv, :mod:`envs.tissue.band`) with no
prescribed values; otherwise the model computes it and passes it in (``predicted``).

Conventions of the kernels: nodal vectors u_ip = [u_y, u_z per node (, e0)], u_ap = [u_x per
node], forces N/m, the blade (y, z, x) m.
"""

from __future__ import annotations

import math

import numpy as np

from envs.numba_cache import kernel
from envs.tissue.band import band_cholesky_solve
from envs.tissue.kernels import (contact_account, contact_jump, contact_phase, contact_scatter,
                                 contact_select, history_rhs, history_step)

__all__ = ["solve_step"]


@kernel
def _predict_block(dtbsv, a, Kq, KGu, sumGg, uP, dofs, c, cu, n_modes):
    """Contact-free prediction of one block: uP with its free DOFs ``dofs`` (the factor's
    elimination order) set to K^-1 (-r_hist) (see TissueModel._predict)."""
    u = uP.copy()
    if dofs.shape[0]:
        if n_modes:
            rhs = history_rhs(a @ Kq, KGu, sumGg, dofs)
        else:
            rhs = np.zeros(dofs.shape[0])
        x = band_cholesky_solve(dtbsv, c, cu, rhs)
        for j in range(dofs.shape[0]):
            u[dofs[j]] = x[j]
    return u


@kernel
def _history(KG_indptr, KG_indices, KG_data, u_new, u_old, q, Kq, KGu, a, Gg, gam, cw, Gi,
             n_modes):
    """(du, viscous dissipation, stored spring energy) of a block's history update (in place)."""
    if n_modes:
        return history_step(KG_indptr, KG_indices, KG_data, u_new, u_old, q, Kq, KGu, a, Gg,
                            gam, cw, Gi)
    return u_new - u_old, 0.0, 0.0


@kernel
def solve_step(resume, predicted, u_ip0, u_ap0, pin_forces0, sel0, attempt,
               dtbsv, a, sumGg, uP_ip, uP_ap, dofs_ip, dofs_ap, c_ip, cu_ip, c_ap, cu_ap,
               ap_zero, pin_nodes, pin_slots, pin_Sinv, has_blade, skip_free, cand, every,
               slot, X, u_ip_old, u_ap_old, W_ip, W_ap, cols_ip, cols_ap, free_ip, free_ap,
               anchor, blade_old, blade_new, fc_ip_old, fc_ap_old, ft_prev, kn, kt, bone_node,
               trib, V, NR, r, mu, tol, max_iter, has_ap, W_nodes, W_prev, jinv_nodes, jinv, Wf_f,
               Wf_prev, pen_prev, h_cut, jump_guard, n_modes, KGi_indptr, KGi_indices,
               KGi_data, q_ip, Kq_ip, KGu_ip, KGa_indptr, KGa_indices, KGa_data, q_ap, Kq_ap,
               KGu_ap, Gg, gam, cw, Gi, ap_quiet, any_prescribed, soft_slot=-1, soft_f=0.0):
    """Prediction, pins, contact, jump check and history update of one step.

    Phase inputs: ``resume`` False starts the step: the prediction is u_ip0 / u_ap0 if
    ``predicted``, else computed from the band factors (c, cu per block, see
    :func:`envs.tissue.band.band_cholesky_solve`; ``ap_zero``: the antiplane prediction is 0);
    the pins (pin_nodes / pin_slots / pin_Sinv, empty without pins) are applied and the contact
    set is screened. ``soft_slot`` >= 0: the compliance slot of a plane node held by a given
    force ``soft_f`` (N/m, along y) instead of a pin (the gradual front release of
    ``TissueConfig.gradual_release``): the force is applied with the pins' (which hold their
    nodes against it), and the contact phase sees the node as free. ``resume`` True continues a contact phase that returned status 1 (its
    u_ip0 / u_ap0 / pin_forces0 / sel0 / attempt as returned, the missing columns added).

    Contact inputs as :func:`envs.tissue.kernels.contact_phase` (``has_blade`` False: no
    contact; ``skip_free`` False: the contact phase even for a step that can skip it, see
    below); jump_guard: reject a contact solution whose nodes jumped further than the blade's
    travel + 3 h_cut (a cut's branch jump). History: the K_G CSR arrays, q, Kq, KGu per block
    (updated in place, only with status 0), the step factors a, Gg, gam, cw and Gi (M,); the
    antiplane block is left alone while ``ap_quiet`` (and nothing is prescribed) and its
    solution is 0.

    Returns (status, attempt, sel (status 1 and 3 only), S, u_ip, u_ap, pin forces (k, 3) of the
    prediction, account (the tuple of contact_account, its f_tissue, f_bone and moment as
    3-tuples of floats), iterations, jinv of S, W_S, W_nodes, Wf_f, Wf, the last iterate
    [u | f | gap] (m, 7) (status 2 and 4 only) and its residual, the pin forces (k, 3) with the
    contact's, the jump and its limit (m), du_ip, du_ap (with prescribed values only),
    viscous dissipation J/m, stored spring energy J/m of ip and ap, whether ip / ap
    were updated, whether the contact phase was skipped). status: 0 done (u_ip / u_ap the
    step's solution); 1 columns missing for S (u_ip / u_ap the pinned prediction: compute
    them and resume); 2 contact not converged; 3 set did not settle; 4 branch jump (the state
    is untouched unless 0)."""
    n_ip = u_ip_old.shape[0]
    n_ap = u_ap_old.shape[0]
    k_pin = pin_slots.shape[0]
    # ---- contact-free prediction and pins
    if resume:
        u_ip, u_ap, pin_forces, sel = u_ip0, u_ap0, pin_forces0, sel0
    else:
        if predicted:
            u_ip, u_ap = u_ip0, u_ap0
        else:
            u_ip = u_ip_old
            if n_ip:
                u_ip = _predict_block(dtbsv, a, Kq_ip, KGu_ip, sumGg, uP_ip, dofs_ip, c_ip,
                                      cu_ip, n_modes)
            u_ap = u_ap_old
            if n_ap:
                if ap_zero:
                    u_ap = np.zeros(n_ap)
                else:
                    u_ap = _predict_block(dtbsv, a, Kq_ap, KGu_ap, sumGg, uP_ap, dofs_ap, c_ap,
                                          cu_ap, n_modes)
        pin_forces = np.zeros((k_pin, 3))
        if k_pin and soft_slot < 0:  # the pinned nodes' u_y is B u, the multipliers -S^-1 B u
            By = np.empty(k_pin)
            for p in range(k_pin):
                By[p] = u_ip[2 * pin_nodes[p]]
            pin_forces[:, 0] = -(pin_Sinv @ By)
            u_ip, u_ap = contact_scatter(u_ip, u_ap, pin_forces, pin_slots, cols_ip, cols_ap,
                                         free_ip, free_ap, has_ap, cand, every, X, blade_new[0],
                                         blade_new[1], V, NR, r)[:2]
        elif soft_slot >= 0:  # the soft node's force too: B u includes its W f
            By = np.empty(k_pin)
            for p in range(k_pin):
                By[p] = u_ip[2 * pin_nodes[p]] + W_ip[2 * pin_slots[p], 2 * soft_slot] * soft_f
            if k_pin:
                pin_forces[:, 0] = -(pin_Sinv @ By)
            f_all = np.zeros((k_pin + 1, 3))
            f_all[:k_pin] = pin_forces
            f_all[k_pin, 0] = soft_f
            s_all = np.empty(k_pin + 1, dtype=np.int64)
            s_all[:k_pin] = pin_slots
            s_all[k_pin] = soft_slot
            u_ip, u_ap = contact_scatter(u_ip, u_ap, f_all, s_all, cols_ip, cols_ap,
                                         free_ip, free_ap, has_ap, cand, every, X, blade_new[0],
                                         blade_new[1], V, NR, r)[:2]
        sel = np.zeros(cand.shape[0], dtype=np.bool_)
    # ---- contact
    status = 0
    S = np.zeros(0, dtype=np.int64)
    it = 0
    jinv_out = jinv
    u = np.zeros((0, 3))
    f = np.zeros((0, 3))
    gap = np.zeros(0)
    rn = 0.0
    lam = pin_forces.copy()
    jump = 0.0
    limit = 0.0
    u_ip_c, u_ap_c = u_ip, u_ap
    skip = True
    if has_blade and not resume:
        travel = math.hypot(blade_new[0] - blade_old[0], blade_new[1] - blade_old[1])
        sel, clear = contact_select(X, u_ip, cand, blade_new[0], blade_new[1], V, NR, r,
                                    2.0 * h_cut + travel)
        # nothing touched the blade before this step and nothing penetrates it in the
        # contact-free prediction: that prediction is the solution (what the contact phase
        # would return after 0 iterations: about half the steps of random-action episodes)
        skip = skip_free and clear and np.isnan(anchor[:, 0]).all()
        if skip:
            S = cand[sel]
            # the phase's record of its set (the chord start), kept if it still fits
            if not (jinv.shape[0] == 3 * S.shape[0] and S.shape[0] == jinv_nodes.shape[0]
                    and (S == jinv_nodes).all()):
                jinv_out = np.zeros((0, 0))
    elif has_blade:
        skip = False
    if skip:
        e = np.zeros(0, dtype=np.int64)
        acc = contact_account(e, np.zeros(0, dtype=np.bool_), np.zeros((0, 3)), gap, gap, gap,
                              np.zeros((0, 3)), X, u_ip_old, u_ip, u_ip, u_ap_old, u_ap,
                              blade_old, blade_new, anchor, fc_ip_old, fc_ap_old, ft_prev,
                              pen_prev, bone_node, trib, V, NR, r, has_ap)
    else:
        (status, attempt, sel, S, u_ip_c, u_ap_c, acc, it, jinv_out, W_prev, W_nodes, Wf_f,
         Wf_prev, u, f, gap, rn, lam_c) = contact_phase(
            sel, attempt, cand, slot, X, u_ip, u_ap, u_ip_old, u_ap_old, W_ip, W_ap, cols_ip,
            cols_ap, free_ip, free_ap, anchor, blade_old, blade_new, fc_ip_old, fc_ap_old,
            ft_prev, kn, kt, bone_node, trib, V, NR, r, mu, tol, max_iter, has_ap, W_nodes,
            W_prev, jinv_nodes, jinv, Wf_f, Wf_prev, pin_slots, pin_Sinv, pen_prev)
        if status == 1:
            u_ip_c, u_ap_c = u_ip, u_ap
        elif status == 0:
            if k_pin:
                lam[:, 0] += lam_c
            if jump_guard and S.shape[0]:
                # in a cut, a face node that stays in contact through a quasi-static step moves
                # by about the blade's travel; one that moved much further jumped to another
                # solution branch (around the sharp edge's apex to the other flank)
                jump = contact_jump(S, u, gap, anchor, u_ip_old, u_ap_old, has_ap)
                limit = (math.hypot(blade_new[0] - blade_old[0], blade_new[1] - blade_old[1])
                         + abs(blade_new[2] - blade_old[2]) + 3.0 * h_cut)
                if jump > limit:
                    status = 4
    # ---- history update
    du_ip = np.zeros(0)
    du_ap = np.zeros(0)
    visc = 0.0
    s_ip = 0.0
    s_ap = 0.0
    ip_done = False
    ap_done = False
    if status == 0:
        if n_ip:
            du_ip, v_, s_ip = _history(KGi_indptr, KGi_indices, KGi_data, u_ip_c, u_ip_old,
                                       q_ip, Kq_ip, KGu_ip, a, Gg, gam, cw, Gi, n_modes)
            visc += v_
            ip_done = True
        if n_ap and not (ap_quiet and not any_prescribed and not u_ap_c.any()):
            du_ap, v_, s_ap = _history(KGa_indptr, KGa_indices, KGa_data, u_ap_c, u_ap_old,
                                       q_ap, Kq_ap, KGu_ap, a, Gg, gam, cw, Gi, n_modes)
            visc += v_
            ap_done = True
    # (each new array returned costs ~0.5-1 us to hand to Python, an input array handed back
    # almost nothing: the 3-vectors go as floats; what the caller reads only in some cases -
    # the last iterate [u | f | gap] (m, 7) for an error, the selection for a resume, du for
    # the work of prescribed values - is replaced by an input array of its type otherwise)
    f_t, f_b, mom = acc[4], acc[5], acc[6]
    account = (acc[0], acc[1], acc[2], acc[3], (f_t[0], f_t[1], f_t[2]), (f_b[0], f_b[1], f_b[2]),
               (mom[0], mom[1], mom[2]), acc[7], acc[8], acc[9], acc[10], acc[11], acc[12],
               acc[13])
    if status == 2 or status == 4:
        iterate = np.empty((gap.shape[0], 7))
        iterate[:, :3] = u
        iterate[:, 3:6] = f
        iterate[:, 6] = gap
    else:
        iterate = pin_forces0  # (not read)
    if status == 0 or status == 2 or status == 4:
        sel = sel0  # (not read)
    if not any_prescribed:
        du_ip = uP_ip  # (not read)
        du_ap = uP_ap
    return (status, attempt, sel, S, u_ip_c, u_ap_c, pin_forces, account, it, jinv_out, W_prev,
            W_nodes, Wf_f, Wf_prev, iterate, rn, lam, jump, limit, du_ip, du_ap, visc, s_ip,
            s_ap, ip_done, ap_done, skip and has_blade)
