"""Compiled time loop of the reduced model (fast path).

One call integrates a batch of ``B`` passages that share speed, train and structure: the step
matrices are assembled and factorised once per time step and applied to all ``B`` right-hand
sides (method-notes §3). Only the vehicles with at least one axle on the section take part in a
step (a vehicle before entry rests on rigid smooth ground at static equilibrium; a vehicle that
has left no longer acts on the bridge).

Global DOF layout: ``[q (2 N_b), then per vehicle: internal DOFs, track coordinates y_r of its
axles]``. Per active vehicle with internal DOFs ``u_i`` and axles ``u_a`` the corresponding
assumption gives ``u_a = G q + H y_r + Pi I`` (Eq. 46) with ``G = Pi R(Psi_r(x_k))^T``; the
condensation of Eq. (49) is applied block by block as ``T^T (.) T`` with
``T = [[I, 0, 0], [0, G, H]]`` over the local coordinates ``[u_i, q, y_r]``.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _interp_rows(table, u_scaled, n):
    """Linear interpolation of ``table[i]`` rows at fractional index ``u_scaled``."""
    if u_scaled < 0.0:
        u_scaled = 0.0
    if u_scaled > n - 1.000001:
        u_scaled = n - 1.000001
    i = int(u_scaled)
    f = u_scaled - i
    return i, f


@njit(cache=True)
def entry_ramp(x, x_lo, x_hi, length):
    """Smooth (C2) load and irregularity ramp at the section ends: value, d/dx, d2/dx2.

    ``w = S((x - x_lo)/L) S((x_hi - x)/L)`` with the quintic smoothstep
    ``S(s) = 10 s^3 - 15 s^4 + 6 s^5`` on ``[0, 1]`` (1 beyond). ``length <= 0``: no ramp.
    """
    if length <= 0.0:
        return 1.0, 0.0, 0.0
    w = 1.0
    dw = 0.0
    ddw = 0.0
    for side in range(2):
        if side == 0:
            u = (x - x_lo) / length
            sgn = 1.0
        else:
            u = (x_hi - x) / length
            sgn = -1.0
        if u >= 1.0:
            continue
        if u < 0.0:
            u = 0.0
        S = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
        dS = 30.0 * u * u * (1.0 - u) * (1.0 - u) * sgn / length
        ddS = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (length * length)
        # product rule with the other side's factor (w, dw, ddw so far)
        ddw = ddw * S + 2.0 * dw * dS + w * ddS
        dw = dw * S + w * dS
        w = w * S
    return w, dw, ddw


@njit(cache=True)
def _invert_small(A, n, out, work):
    """Gauss-Jordan inverse with partial pivoting of ``A[:n, :n]`` into ``out[:n, :n]``.

    For the vehicle blocks (n <= ~10) and the bridge Schur complement (n = 2 N_b) this avoids
    LAPACK's call overhead. ``work`` is a scratch array of at least ``(n, 2 n)``.
    """
    W = work
    for i in range(n):
        for j in range(n):
            W[i, j] = A[i, j]
            W[i, n + j] = 1.0 if i == j else 0.0
    for c in range(n):
        piv = c
        best = abs(W[c, c])
        for r in range(c + 1, n):
            if abs(W[r, c]) > best:
                best = abs(W[r, c])
                piv = r
        if piv != c:
            for j in range(2 * n):
                tmp = W[c, j]
                W[c, j] = W[piv, j]
                W[piv, j] = tmp
        inv_p = 1.0 / W[c, c]
        for j in range(2 * n):
            W[c, j] *= inv_p
        for r in range(n):
            if r != c:
                f = W[r, c]
                if f != 0.0:
                    for j in range(2 * n):
                        W[r, j] -= f * W[c, j]
    for i in range(n):
        for j in range(n):
            out[i, j] = W[i, n + j]


@njit(cache=True)
def _block_solve(E, R, nq, starts, sizes, n_blocks, Jinv, Zb_buf, Zr_buf, S, Sinv, rb, dq,
                 work, Ebv_buf, tmpv_buf):
    """Solve ``E X = R`` for the arrow-structured step matrix, overwriting ``R`` with ``X``.

    ``E`` couples the bridge coordinates ``[0, nq)`` with every vehicle block
    ``[starts[j], starts[j] + sizes[j])`` (consecutive from ``nq``); vehicle blocks do not
    couple with each other (each car acts on the bridge through its own axles only). Each
    block is eliminated onto the bridge coordinates (Schur complement), the small bridge
    system is solved for all right-hand sides, and the blocks are back-substituted.

    All other arguments are preallocated work arrays (nothing is allocated per step):
    ``Jinv (n_v, nmax**2)``, ``Zb_buf, Ebv_buf (>= n_tot nq)``, ``Zr_buf, tmpv_buf (>= n_tot
    B)``, ``S, Sinv (nq, nq)``, ``rb, dq (nq, B)``, ``work (>= n, >= 2 n)`` for the largest
    block. The products over the batch are BLAS calls on contiguous views.
    """
    B = R.shape[1]
    n = R.shape[0]
    nv = n - nq
    Zb = Zb_buf[:nv * nq].reshape((nv, nq))
    Zr = Zr_buf[:nv * B].reshape((nv, B))
    for j in range(n_blocks):
        p = starts[j]
        nc = sizes[j]
        Jj = Jinv[j, :nc * nc].reshape((nc, nc))
        _invert_small(E[p:p + nc, p:p + nc], nc, Jj, work)
        o = p - nq
        for i in range(nc):
            for m in range(nq):
                acc = 0.0
                for c in range(nc):
                    acc += Jj[i, c] * E[p + c, m]
                Zb[o + i, m] = acc
        np.dot(Jj, R[p:p + nc], Zr[o:o + nc])
    # Schur complement S = E_bb - E_bv Zb and reduced right-hand side rb = R_b - E_bv Zr
    Ebv = Ebv_buf[:nq * nv].reshape((nq, nv))
    for r in range(nq):
        for c in range(nv):
            Ebv[r, c] = E[r, nq + c]
    for r in range(nq):
        for m in range(nq):
            acc = E[r, m]
            for c in range(nv):
                acc -= Ebv[r, c] * Zb[c, m]
            S[r, m] = acc
    if nv > 0:
        np.dot(Ebv, Zr, dq)
        for r in range(nq):
            for b in range(B):
                rb[r, b] = R[r, b] - dq[r, b]
    else:
        for r in range(nq):
            for b in range(B):
                rb[r, b] = R[r, b]
    _invert_small(S, nq, Sinv, work)
    np.dot(Sinv, rb, dq)
    for r in range(nq):
        for b in range(B):
            R[r, b] = dq[r, b]
    if nv > 0:
        tmpv = tmpv_buf[:nv * B].reshape((nv, B))
        np.dot(Zb, dq, tmpv)
        for i in range(nv):
            for b in range(B):
                R[nq + i, b] = Zr[i, b] - tmpv[i, b]


@njit(cache=True)
def _product_peaks(op, Y, peaks, values, hist, rec, recording):
    """``peaks[i, b] = max(peaks[i, b], |(op Y)[i, b]|)``.

    ``op (n, nq)`` maps the modal coordinates ``Y (nq, B)`` to ``n`` output points;
    ``values`` is a flat scratch array of at least ``n B``. With ``recording`` the values also
    go to ``hist[rec, b, i]``.
    """
    n = op.shape[0]
    B = Y.shape[1]
    out = values[:n * B].reshape((n, B))
    np.dot(op, Y, out)
    for i in range(n):
        for b in range(B):
            a = abs(out[i, b])
            if a > peaks[i, b]:
                peaks[i, b] = a
    if recording:
        for i in range(n):
            for b in range(B):
                hist[rec, b, i] = out[i, b]


@njit(cache=True)
def passage_kernel(dt, v, n_steps, gam, bet, x_lo, x_hi, axle_margin, ramp_length,
                   axle_l, axle_F, veh_axle0, veh_nax, veh_nint, veh_off, Mc, Cc, Kc,
                   m_r, c_r, k_r, rho_r, c_f, with_track,
                   tab_x0, tab_h, tab_psi, tab_cpsi, tab_cphi,
                   Cbb, Kbb, S_real,
                   irr_x0, irr_h, irr,
                   out_d, out_a, out_rel, sup_d, sup_a, axle_outputs,
                   record_every,
                   pk_bd, pk_ba, pk_rel, pk_sd, pk_sa, pk_ad, pk_aa, pk_cf,
                   h_bd, h_ba, h_rel, h_sd, h_sa, h_ad, h_aa, h_cf):
    """Integrate the batch; fill the peak arrays (and history arrays if record_every > 0).

    Shapes: ``irr (n_irr, 3, B)`` (I, I_x, I_xx on a grid from ``irr_x0`` with ``irr_h``),
    ``tab_psi (n_tab, 3, 2Nb)``, ``tab_cpsi/tab_cphi (n_tab, 2Nb)``, ``Mc/Cc/Kc (N_v, nmax,
    nmax)``, ``out_* (n_x, 2Nb)`` (``out_rel``: deflection relative to the chord between the
    bearings, Eq. 55), ``sup_* (2, 2Nb)``, peaks point-major ``(n, B)``, histories
    ``(n_rec, B, n)``. ``axle_outputs`` False skips the axle kinematics and contact forces
    (their peaks stay 0), which a Monte Carlo study of the deck does not use.

    Every work array is allocated once before the time loop: allocating per step costs page
    faults when the allocator returns memory to the system eagerly (as dask workers configure
    it with ``MALLOC_TRIM_THRESHOLD_``), which once doubled the run time under dask.
    """
    nq = Cbb.shape[0]
    n_veh = veh_axle0.shape[0]
    n_axles = axle_l.shape[0]
    B = irr.shape[2]
    n_tab = tab_psi.shape[0]
    n_irr = irr.shape[0]
    n_tot = nq
    for j in range(n_veh):
        n_tot += veh_nint[j] + veh_nax[j]
    X = np.zeros((n_tot, B))
    V = np.zeros((n_tot, B))
    A = np.zeros((n_tot, B))
    nmax = Mc.shape[1]
    n_loc_max = nmax + nq
    n_work = max(nq, nmax)
    # per-axle kinematic rows (reused every step)
    G = np.zeros((n_axles, nq))
    Gd = np.zeros((n_axles, nq))
    Gdd = np.zeros((n_axles, nq))
    hy = np.zeros(n_axles)
    on = np.zeros(n_axles, dtype=np.bool_)
    cpsi = np.zeros((n_axles, nq))
    cphi = np.zeros((n_axles, nq))
    irr_vals = np.zeros((n_axles, 3, B))
    active = np.zeros(n_veh, dtype=np.bool_)
    on_slot = np.zeros(n_axles, dtype=np.int64)
    F_eff = np.zeros(n_axles)
    blk_start = np.zeros(n_veh, dtype=np.int64)
    blk_size = np.zeros(n_veh, dtype=np.int64)
    blk = np.zeros(n_veh, dtype=np.int64)
    idx = np.zeros(n_tot, dtype=np.int64)
    loc = np.zeros(n_loc_max, dtype=np.int64)
    PM = np.zeros((nmax, n_loc_max))
    PC = np.zeros((nmax, n_loc_max))
    PK = np.zeros((nmax, n_loc_max))
    # step matrices and right-hand sides: flat buffers viewed at the active size of each step
    M_buf = np.zeros(n_tot * n_tot)
    C_buf = np.zeros(n_tot * n_tot)
    K_buf = np.zeros(n_tot * n_tot)
    E_buf = np.zeros(n_tot * n_tot)
    KC_buf = np.zeros(2 * n_tot * n_tot)
    W_buf = np.zeros(n_tot * 3 * n_axles)
    irr_buf = np.zeros(3 * n_axles * B)
    XV_buf = np.zeros(2 * n_tot * B)
    R_buf = np.zeros(n_tot * B)
    RW_buf = np.zeros(n_tot * B)
    fs = np.zeros(n_tot)
    # block solve work arrays
    Jinv_w = np.zeros((n_veh, nmax * nmax))
    Zb_w = np.zeros(n_tot * nq)
    Zr_w = np.zeros(n_tot * B)
    Ebv_w = np.zeros(n_tot * nq)
    tmpv_w = np.zeros(n_tot * B)
    S_w = np.zeros((nq, nq))
    Sinv_w = np.zeros((nq, nq))
    rb_w = np.zeros((nq, B))
    dq_w = np.zeros((nq, B))
    gj_work = np.zeros((n_work, 2 * n_work))
    # output work arrays
    tmp_b = np.zeros(B)
    out_buf = np.zeros(max(out_d.shape[0], 2) * B)
    Ua = np.zeros((n_axles, B))
    Uad = np.zeros((n_axles, B))
    Uadd = np.zeros((n_axles, B))
    Sqd = np.zeros((nq, B))
    uc = np.zeros((nmax, B))
    ucd = np.zeros((nmax, B))
    ucdd = np.zeros((nmax, B))
    rec = 0
    for step in range(n_steps):
        t = (step + 1) * dt
        # --- axle positions and tables ------------------------------------------------------
        for k in range(n_axles):
            xk = v * t - axle_l[k] + x_lo
            on[k] = (xk >= x_lo) and (xk <= x_hi)
            if on[k]:
                i, f = _interp_rows(tab_psi, (xk - tab_x0) / tab_h, n_tab)
                for m in range(nq):
                    G[k, m] = (1.0 - f) * tab_psi[i, 0, m] + f * tab_psi[i + 1, 0, m]
                    Gd[k, m] = v * ((1.0 - f) * tab_psi[i, 1, m] + f * tab_psi[i + 1, 1, m])
                    Gdd[k, m] = v * v * ((1.0 - f) * tab_psi[i, 2, m] + f * tab_psi[i + 1, 2, m])
                    cpsi[k, m] = (1.0 - f) * tab_cpsi[i, m] + f * tab_cpsi[i + 1, m]
                    cphi[k, m] = (1.0 - f) * tab_cphi[i, m] + f * tab_cphi[i + 1, m]
                hy[k] = 1.0 if with_track else 0.0
                # the axle comes onto the truncated track smoothly: static load and
                # irregularity ramp in over ramp_length (no Heaviside transient, cf. Fig. 9)
                w, dw, ddw = entry_ramp(xk, x_lo, x_hi, ramp_length)
                F_eff[k] = w * axle_F[k]
                i2, f2 = _interp_rows(irr, (xk - irr_x0) / irr_h, n_irr)
                for b in range(B):
                    i0 = (1.0 - f2) * irr[i2, 0, b] + f2 * irr[i2 + 1, 0, b]
                    i1 = (1.0 - f2) * irr[i2, 1, b] + f2 * irr[i2 + 1, 1, b]
                    i2v = (1.0 - f2) * irr[i2, 2, b] + f2 * irr[i2 + 1, 2, b]
                    irr_vals[k, 0, b] = w * i0
                    irr_vals[k, 1, b] = dw * i0 + w * i1
                    irr_vals[k, 2, b] = ddw * i0 + 2.0 * dw * i1 + w * i2v
            else:
                for m in range(nq):
                    G[k, m] = 0.0
                    Gd[k, m] = 0.0
                    Gdd[k, m] = 0.0
                hy[k] = 0.0
        # --- active set ---------------------------------------------------------------------
        n_act = nq
        for j in range(n_veh):
            active[j] = False
            for a in range(veh_nax[j]):
                if on[veh_axle0[j] + a]:
                    active[j] = True
            if active[j]:
                n_act += veh_nint[j] + veh_nax[j]
        for m in range(nq):
            idx[m] = m
        pos = nq
        for j in range(n_veh):
            blk[j] = 0
            if active[j]:
                blk[j] = pos
                for c in range(veh_nint[j] + veh_nax[j]):
                    idx[pos + c] = veh_off[j] + c
                pos += veh_nint[j] + veh_nax[j]
        n_on = 0
        for k in range(n_axles):
            if on[k]:
                on_slot[k] = n_on
                n_on += 1
        nw = 3 * n_on
        M = M_buf[:n_act * n_act].reshape((n_act, n_act))
        C = C_buf[:n_act * n_act].reshape((n_act, n_act))
        K = K_buf[:n_act * n_act].reshape((n_act, n_act))
        E = E_buf[:n_act * n_act].reshape((n_act, n_act))
        KC = KC_buf[:2 * n_act * n_act].reshape((n_act, 2 * n_act))
        XV = XV_buf[:2 * n_act * B].reshape((2 * n_act, B))
        R = R_buf[:n_act * B].reshape((n_act, B))
        M[:, :] = 0.0
        C[:, :] = 0.0
        K[:, :] = 0.0
        for r in range(n_act):
            fs[r] = 0.0
        Wm = W_buf[:n_act * nw].reshape((n_act, nw))
        Wm[:, :] = 0.0
        irr_on = irr_buf[:nw * B].reshape((nw, B))
        for k in range(n_axles):
            if on[k]:
                s = on_slot[k]
                for d in range(3):
                    for b in range(B):
                        irr_on[3 * s + d, b] = irr_vals[k, d, b]
        for r in range(nq):
            for c in range(nq):
                C[r, c] = Cbb[r, c]
                K[r, c] = Kbb[r, c]
        # --- vehicle blocks: T^T (.) T --------------------------------------------------------
        for j in range(n_veh):
            if not active[j]:
                continue
            ni = veh_nint[j]
            na = veh_nax[j]
            nc = ni + na
            nl = ni + nq + na
            a0 = veh_axle0[j]
            p = blk[j]
            for i in range(ni):
                loc[i] = p + i
            for m in range(nq):
                loc[ni + m] = m
            for a in range(na):
                loc[ni + nq + a] = p + ni + a
            Mj = Mc[j]
            Cj = Cc[j]
            Kj = Kc[j]
            # P = Mat @ T (+ derivative terms), shape (nc, nl)
            for r in range(nc):
                for c in range(ni):
                    PM[r, c] = Mj[r, c]
                    PC[r, c] = Cj[r, c]
                    PK[r, c] = Kj[r, c]
                for m in range(nq):
                    PM[r, ni + m] = 0.0
                    PC[r, ni + m] = 0.0
                    PK[r, ni + m] = 0.0
                for a in range(na):
                    k = a0 + a
                    mm = Mj[r, ni + a]
                    cc = Cj[r, ni + a]
                    kk = Kj[r, ni + a]
                    if (mm == 0.0 and cc == 0.0 and kk == 0.0) or not on[k]:
                        continue  # vehicle matrices are sparse; off-section axles have G = 0
                    for m in range(nq):
                        PM[r, ni + m] += mm * G[k, m]
                        PC[r, ni + m] += cc * G[k, m] + 2.0 * mm * Gd[k, m]
                        PK[r, ni + m] += kk * G[k, m] + cc * Gd[k, m] + mm * Gdd[k, m]
                for a in range(na):
                    h = hy[a0 + a]
                    PM[r, ni + nq + a] = Mj[r, ni + a] * h
                    PC[r, ni + nq + a] = Cj[r, ni + a] * h
                    PK[r, ni + nq + a] = Kj[r, ni + a] * h
            # T^T P scattered into the active system
            for c in range(nl):
                lc = loc[c]
                for i in range(ni):
                    M[p + i, lc] += PM[i, c]
                    C[p + i, lc] += PC[i, c]
                    K[p + i, lc] += PK[i, c]
                for a in range(na):
                    k = a0 + a
                    if not on[k]:
                        continue
                    pm = PM[ni + a, c]
                    pc = PC[ni + a, c]
                    pk = PK[ni + a, c]
                    if pm == 0.0 and pc == 0.0 and pk == 0.0:
                        continue
                    for m in range(nq):
                        g = G[k, m]
                        M[m, lc] += g * pm
                        C[m, lc] += g * pc
                        K[m, lc] += g * pk
                    h = hy[k]
                    M[p + ni + a, lc] += h * pm
                    C[p + ni + a, lc] += h * pc
                    K[p + ni + a, lc] += h * pk
            # static loads and irregularity loads: T^T (F - Mc Yddot - Cc Ydot - Kc Y)
            for a in range(na):
                k = a0 + a
                if not on[k]:
                    continue
                h = hy[k]
                for m in range(nq):
                    fs[m] += G[k, m] * F_eff[k]
                fs[p + ni + a] += h * F_eff[k]
                col = 3 * on_slot[k]
                for r in range(nc):
                    wk = -Kj[r, ni + a]
                    wc = -Cj[r, ni + a] * v
                    wm = -Mj[r, ni + a] * v * v
                    if wk == 0.0 and wc == 0.0 and wm == 0.0:
                        continue
                    if r < ni:
                        Wm[p + r, col] += wk
                        Wm[p + r, col + 1] += wc
                        Wm[p + r, col + 2] += wm
                    else:
                        kr = a0 + r - ni
                        if not on[kr]:
                            continue
                        hr = hy[kr]
                        for m in range(nq):
                            Wm[m, col] += G[kr, m] * wk
                            Wm[m, col + 1] += G[kr, m] * wc
                            Wm[m, col + 2] += G[kr, m] * wm
                        Wm[p + r, col] += hr * wk
                        Wm[p + r, col + 1] += hr * wc
                        Wm[p + r, col + 2] += hr * wm
            # track SDOF rows of the vehicle's axles and their coupling to the bridge (Eq. 34, 35)
            for a in range(na):
                k = a0 + a
                rr = p + ni + a
                M[rr, rr] += m_r
                C[rr, rr] += c_r
                K[rr, rr] += k_r
                if on[k] and with_track:
                    for m in range(nq):
                        # Rail inertia coupling M_br (Eq. 35) taken as M_r Psi(x_k), the rail
                        # mass of the axle's own Rayleigh-Ritz coordinate (the literal integral
                        # is ~ (2/beta) rho A_r Psi, 4/3 of it). Chosen for stability: with any
                        # other value, eliminating y_r leaves the first-order bridge block an
                        # indefinite mass m_a (M_r Psi - M_br) Psi^T / (m_a + M_r), whose
                        # spurious real roots made Newmark diverge late at small dt. Effect on
                        # deck peaks: +0.4 % at L/4 in the §5.1 case (docs/validation.md).
                        mb = m_r * G[k, m]
                        cb = c_f * (cpsi[k, m] - cphi[k, m])
                        M[m, rr] += mb
                        C[m, rr] += cb
                        C[rr, m] += cb
                        # track rows: M_rb qddot -> M_rb S_b qdot, as the paper's Delta M_b S_b
                        for l in range(nq):
                            C[rr, m] += m_r * G[k, l] * S_real[l, m]
        if not with_track:
            # w_r^(f) = 0: the axle masses sit rigidly on the first-order bridge coordinates,
            # whose truncated modal mobility is not passive at high frequency (spurious real
            # root); as the paper does with Delta M_b S_b, inertia on q uses S_b qdot for qddot
            for r in range(n_act):
                for l in range(nq):
                    acc = 0.0
                    for m in range(nq):
                        acc += M[r, m] * S_real[m, l]
                    C[r, l] += acc
                for m in range(nq):
                    M[r, m] = 0.0
        # --- Newmark step (acceleration form) -----------------------------------------------
        cg = gam * dt
        kb = bet * dt * dt
        for r in range(n_act):
            for c in range(n_act):
                E[r, c] = M[r, c] + cg * C[r, c] + kb * K[r, c]
                KC[r, c] = K[r, c]
                KC[r, n_act + c] = C[r, c]
        for r in range(n_act):
            g = idx[r]
            for b in range(B):
                XV[r, b] = X[g, b] + dt * V[g, b] + dt * dt * (0.5 - bet) * A[g, b]
                XV[n_act + r, b] = V[g, b] + dt * (1.0 - gam) * A[g, b]
        # R = fs + W irr - [K C] [x; v]
        np.dot(KC, XV, R)
        if n_on > 0:
            RW = RW_buf[:n_act * B].reshape((n_act, B))
            np.dot(Wm, irr_on, RW)
            for r in range(n_act):
                for b in range(B):
                    R[r, b] = fs[r] + RW[r, b] - R[r, b]
        else:
            for r in range(n_act):
                for b in range(B):
                    R[r, b] = fs[r] - R[r, b]
        n_blk = 0
        for j in range(n_veh):
            if active[j]:
                blk_start[n_blk] = blk[j]
                blk_size[n_blk] = veh_nint[j] + veh_nax[j]
                n_blk += 1
        _block_solve(E, R, nq, blk_start, blk_size, n_blk, Jinv_w, Zb_w, Zr_w,
                     S_w, Sinv_w, rb_w, dq_w, gj_work, Ebv_w, tmpv_w)
        for r in range(n_act):
            g = idx[r]
            for b in range(B):
                A[g, b] = R[r, b]
                X[g, b] = XV[r, b] + bet * dt * dt * R[r, b]
                V[g, b] = XV[n_act + r, b] + gam * dt * R[r, b]
        # --- outputs: peaks of the deck and support responses at the points -------------------
        recording = record_every > 0 and (step + 1) % record_every == 0 and rec < h_bd.shape[0]
        q = X[:nq]
        qd = V[:nq]
        _product_peaks(out_d, q, pk_bd, out_buf, h_bd, rec, recording)
        _product_peaks(out_a, qd, pk_ba, out_buf, h_ba, rec, recording)
        _product_peaks(out_rel, q, pk_rel, out_buf, h_rel, rec, recording)
        _product_peaks(sup_d, q, pk_sd, out_buf, h_sd, rec, recording)
        _product_peaks(sup_a, qd, pk_sa, out_buf, h_sa, rec, recording)
        # axles on the section: u_a, its rate and acceleration (Eq. 46, C.1, C.2)
        if axle_outputs and n_on > 0:
            if not with_track:  # consistent with the S_b substitution above
                for r in range(nq):
                    for b in range(B):
                        Sqd[r, b] = 0.0
                    for m in range(nq):
                        f = S_real[r, m]
                        for b in range(B):
                            Sqd[r, b] += f * V[m, b]
            for k in range(n_axles):
                if not on[k]:
                    continue
                for b in range(B):
                    Ua[k, b] = 0.0
                    Uad[k, b] = 0.0
                    Uadd[k, b] = 0.0
                for m in range(nq):
                    g = G[k, m]
                    gd = Gd[k, m]
                    gdd = Gdd[k, m]
                    if with_track:
                        for b in range(B):
                            Ua[k, b] += g * X[m, b]
                            Uad[k, b] += g * V[m, b] + gd * X[m, b]
                            Uadd[k, b] += g * A[m, b] + 2.0 * gd * V[m, b] + gdd * X[m, b]
                    else:
                        for b in range(B):
                            Ua[k, b] += g * X[m, b]
                            Uad[k, b] += g * V[m, b] + gd * X[m, b]
                            Uadd[k, b] += g * Sqd[m, b] + 2.0 * gd * V[m, b] + gdd * X[m, b]
            for j in range(n_veh):
                if not active[j]:
                    continue
                ni = veh_nint[j]
                na = veh_nax[j]
                nc = ni + na
                a0 = veh_axle0[j]
                o = veh_off[j]
                for i in range(ni):
                    for b in range(B):
                        uc[i, b] = X[o + i, b]
                        ucd[i, b] = V[o + i, b]
                        ucdd[i, b] = A[o + i, b]
                for a in range(na):
                    k = a0 + a
                    if not on[k]:
                        for b in range(B):
                            uc[ni + a, b] = 0.0
                            ucd[ni + a, b] = 0.0
                            ucdd[ni + a, b] = 0.0
                        continue
                    yr = o + ni + a
                    h = hy[k]
                    for b in range(B):
                        uc[ni + a, b] = Ua[k, b] + h * X[yr, b] + irr_vals[k, 0, b]
                        ucd[ni + a, b] = Uad[k, b] + h * V[yr, b] + v * irr_vals[k, 1, b]
                        ucdd[ni + a, b] = Uadd[k, b] + h * A[yr, b] + v * v * irr_vals[k, 2, b]
                for a in range(na):
                    k = a0 + a
                    if not on[k]:
                        continue
                    # peaks only away from the section ends (entry/exit transient of the
                    # truncated track); histories keep everything
                    xk = v * t - axle_l[k] + x_lo
                    interior = (xk >= x_lo + axle_margin) and (xk <= x_hi - axle_margin)
                    for b in range(B):
                        tmp_b[b] = F_eff[k]
                    for c in range(nc):
                        fm = Mc[j, ni + a, c]
                        fc = Cc[j, ni + a, c]
                        fk = Kc[j, ni + a, c]
                        if fm == 0.0 and fc == 0.0 and fk == 0.0:
                            continue
                        for b in range(B):
                            tmp_b[b] -= fm * ucdd[c, b] + fc * ucd[c, b] + fk * uc[c, b]
                    if interior:
                        for b in range(B):
                            if abs(uc[ni + a, b]) > pk_ad[k, b]:
                                pk_ad[k, b] = abs(uc[ni + a, b])
                            if abs(ucdd[ni + a, b]) > pk_aa[k, b]:
                                pk_aa[k, b] = abs(ucdd[ni + a, b])
                            if abs(tmp_b[b]) > pk_cf[k, b]:
                                pk_cf[k, b] = abs(tmp_b[b])
                    if recording:
                        for b in range(B):
                            h_ad[rec, b, k] = uc[ni + a, b]
                            h_aa[rec, b, k] = ucdd[ni + a, b]
                            h_cf[rec, b, k] = tmp_b[b]
        if recording:
            rec += 1
    return rec
