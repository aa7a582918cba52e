"""Compiled loop of the three-axis engine (Numba, cached). Plain arrays in and out.

State ``x = [omega (3), eta (N), eta' (N), h (n_w)]``, attitude ``q`` (4, scalar first).
Between controller samples (zero-order hold) each of the ``m`` sub-steps is one step of the
integrating-factor (Lawson) fourth-order Runge-Kutta method: the linear part ``x' = A x + B c``
(the flexible structure about the undeformed attitude, the wheels' momentum, the held torque
channels ``c``) is propagated exactly by precomputed matrix exponentials, the nonlinear part
``B n(x)`` (gyroscopic torque, wheel friction) and the quaternion kinematics by RK4 stages.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

PID = 0
VSOFC = 1


@njit(cache=True, nogil=True)
def allocate_wheels(tau_c, Gp, umax, hmax, h, dt, mode, u):
    """``u = -G^+ tau_c`` limited in torque and momentum (``mode`` 0 scale, 1 clip).

    Returns 1 if a limit acted (the command was scaled or a wheel clipped), else 0.
    """
    nw = u.shape[0]
    for i in range(nw):
        acc = 0.0
        for j in range(3):
            acc -= Gp[i, j] * tau_c[j]
        u[i] = acc
    hit = 0
    if mode == 0:
        s = 1.0
        for i in range(nw):
            a = abs(u[i])
            if a > umax[i]:
                s = min(s, umax[i] / a)
            if a > 0.0 and math.isfinite(hmax[i]) and u[i] * h[i] >= 0.0:
                room = hmax[i] - abs(h[i])
                if room <= 0.0:
                    s = 0.0
                elif a * dt > room:
                    s = min(s, room / (a * dt))
        if s < 1.0:
            hit = 1
            for i in range(nw):
                u[i] *= s
    else:
        for i in range(nw):
            if u[i] > umax[i]:
                u[i] = umax[i]
                hit = 1
            elif u[i] < -umax[i]:
                u[i] = -umax[i]
                hit = 1
            if math.isfinite(hmax[i]) and u[i] * h[i] >= 0.0 and u[i] != 0.0:
                room = max(hmax[i] - abs(h[i]), 0.0)
                if abs(u[i]) * dt > room:
                    u[i] = math.copysign(room / dt, u[i]) if dt > 0.0 else 0.0
                    hit = 1
    return hit


@njit(cache=True, nogil=True)
def limit_body(tau_c, lim, mode, T):
    """A direct body torque: ``tau_c`` scaled (mode 0) or clipped per axis (1) to ``lim``."""
    hit = 0
    if mode == 0:
        s = 1.0
        for i in range(3):
            a = abs(tau_c[i])
            if a > lim[i]:
                s = min(s, lim[i] / a)
        for i in range(3):
            T[i] = tau_c[i] * s if s < 1.0 else tau_c[i]
        if s < 1.0:
            hit = 1
    else:
        for i in range(3):
            t = tau_c[i]
            if t > lim[i]:
                t = lim[i]
                hit = 1
            elif t < -lim[i]:
                t = -lim[i]
                hit = 1
            T[i] = t
    return hit


@njit(cache=True, nogil=True)
def _nonlinear(x, N, nw, Jw, Dt, Gw, Js, visc, coul, cspeed, out):
    """Channels ``n(x)``: gyroscopic torque ``-omega x (J_w omega + Delta^T eta' + G h)`` and
    friction ``u_f`` (torque on the body ``-G u_f``, on the wheels ``u_f``)."""
    w0 = x[0]
    w1 = x[1]
    w2 = x[2]
    H0 = Jw[0, 0] * w0 + Jw[0, 1] * w1 + Jw[0, 2] * w2
    H1 = Jw[1, 0] * w0 + Jw[1, 1] * w1 + Jw[1, 2] * w2
    H2 = Jw[2, 0] * w0 + Jw[2, 1] * w1 + Jw[2, 2] * w2
    o = 3 + N
    for i in range(N):
        ed = x[o + i]
        H0 += Dt[0, i] * ed
        H1 += Dt[1, i] * ed
        H2 += Dt[2, i] * ed
    o = 3 + 2 * N
    for i in range(nw):
        hi = x[o + i]
        H0 += Gw[0, i] * hi
        H1 += Gw[1, i] * hi
        H2 += Gw[2, i] * hi
    out[0] = -(w1 * H2 - w2 * H1)
    out[1] = -(w2 * H0 - w0 * H2)
    out[2] = -(w0 * H1 - w1 * H0)
    for i in range(nw):
        if visc[i] == 0.0 and coul[i] == 0.0:
            out[3 + i] = 0.0
            continue
        Om = x[o + i] / Js[i] - (Gw[0, i] * w0 + Gw[1, i] * w1 + Gw[2, i] * w2)
        uf = -(visc[i] * Om + coul[i] * math.tanh(Om / cspeed))
        out[3 + i] = uf
        out[0] -= Gw[0, i] * uf
        out[1] -= Gw[1, i] * uf
        out[2] -= Gw[2, i] * uf


@njit(cache=True, nogil=True)
def _qdot(q, x, out):
    """``q' = 1/2 q (x) (0, omega)`` (Hamilton product, scalar first)."""
    w0 = x[0]
    w1 = x[1]
    w2 = x[2]
    out[0] = -0.5 * (q[1] * w0 + q[2] * w1 + q[3] * w2)
    out[1] = 0.5 * (q[0] * w0 + q[2] * w2 - q[3] * w1)
    out[2] = 0.5 * (q[0] * w1 + q[3] * w0 - q[1] * w2)
    out[3] = 0.5 * (q[0] * w2 + q[1] * w1 - q[2] * w0)


@njit(cache=True, nogil=True)
def _affine(P, x, Gc, out):
    """``out = P x + Gc`` (Gc precomputed)."""
    n = x.shape[0]
    for i in range(n):
        acc = Gc[i]
        for j in range(n):
            acc += P[i, j] * x[j]
        out[i] = acc


@njit(cache=True, nogil=True)
def _addmul(out, a, Bm, k):
    """``out += a Bm k``."""
    n, nc = Bm.shape
    for i in range(n):
        acc = 0.0
        for j in range(nc):
            acc += Bm[i, j] * k[j]
        out[i] += a * acc


@njit(cache=True, nogil=True)
def lawson_step(x, q, c, h, E, E2, EB, E2B, Bn, Gm, G2m, N, nw, Jw, Dt, Gw, Js, visc, coul,
                cspeed, renorm, wk):
    """One sub-step of Lawson RK4 of length ``h`` with the channels ``c`` held; in place."""
    n = x.shape[0]
    nc = c.shape[0]
    g1 = wk[0]
    g2 = wk[1]
    b1 = wk[2]
    b2 = wk[3]
    xs = wk[4]
    acc = wk[5]
    K1 = wk[6][:nc]
    K2 = wk[7][:nc]
    K3 = wk[8][:nc]
    K4 = wk[9][:nc]
    # Gm c, G2m c
    for i in range(n):
        a1 = 0.0
        a2 = 0.0
        for j in range(nc):
            a1 += Gm[i, j] * c[j]
            a2 += G2m[i, j] * c[j]
        g1[i] = a1
        g2[i] = a2
    _affine(E, x, g1, b1)
    _affine(E2, x, g2, b2)
    Q1 = wk[10][:4]
    Q2 = wk[11][:4]
    Q3 = wk[12][:4]
    Q4 = wk[13][:4]
    qs = wk[14][:4]
    _nonlinear(x, N, nw, Jw, Dt, Gw, Js, visc, coul, cspeed, K1)
    _qdot(q, x, Q1)
    for i in range(n):
        xs[i] = b2[i]
    _addmul(xs, 0.5 * h, E2B, K1)
    for i in range(4):
        qs[i] = q[i] + 0.5 * h * Q1[i]
    _nonlinear(xs, N, nw, Jw, Dt, Gw, Js, visc, coul, cspeed, K2)
    _qdot(qs, xs, Q2)
    for i in range(n):
        xs[i] = b2[i]
    _addmul(xs, 0.5 * h, Bn, K2)
    for i in range(4):
        qs[i] = q[i] + 0.5 * h * Q2[i]
    _nonlinear(xs, N, nw, Jw, Dt, Gw, Js, visc, coul, cspeed, K3)
    _qdot(qs, xs, Q3)
    for i in range(n):
        xs[i] = b1[i]
    _addmul(xs, h, E2B, K3)
    for i in range(4):
        qs[i] = q[i] + h * Q3[i]
    _nonlinear(xs, N, nw, Jw, Dt, Gw, Js, visc, coul, cspeed, K4)
    _qdot(qs, xs, Q4)
    for j in range(nc):
        K2[j] += K3[j]
    for i in range(n):
        acc[i] = 0.0
    _addmul(acc, 1.0, EB, K1)
    _addmul(acc, 2.0, E2B, K2)
    _addmul(acc, 1.0, Bn, K4)
    for i in range(n):
        x[i] = b1[i] + (h / 6.0) * acc[i]
    for i in range(4):
        q[i] = q[i] + (h / 6.0) * (Q1[i] + 2.0 * Q2[i] + 2.0 * Q3[i] + Q4[i])
    if renorm:
        s = 1.0 / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        for i in range(4):
            q[i] *= s


@njit(cache=True, nogil=True)
def _error(q, qr, err_mode, qe, phi):
    """``q_e = q_ref^-1 (x) q`` (shortest: q_e0 >= 0) and the error vector ``phi``."""
    a0 = qr[0]
    a1 = -qr[1]
    a2 = -qr[2]
    a3 = -qr[3]
    qe[0] = a0 * q[0] - a1 * q[1] - a2 * q[2] - a3 * q[3]
    qe[1] = a0 * q[1] + a1 * q[0] + a2 * q[3] - a3 * q[2]
    qe[2] = a0 * q[2] - a1 * q[3] + a2 * q[0] + a3 * q[1]
    qe[3] = a0 * q[3] + a1 * q[2] - a2 * q[1] + a3 * q[0]
    if qe[0] < 0.0:
        for i in range(4):
            qe[i] = -qe[i]
    vn = math.sqrt(qe[1] * qe[1] + qe[2] * qe[2] + qe[3] * qe[3])
    if err_mode == 0 and vn > 0.0:
        f = 2.0 * math.atan2(vn, qe[0]) / vn
    else:
        f = 2.0
    for i in range(3):
        phi[i] = f * qe[i + 1]


@njit(cache=True, nogil=True)
def _rot_t(qe, v, out):
    """``out = R(q_e)^T v``: a reference-frame vector in body components."""
    q0, q1, q2, q3 = qe[0], qe[1], qe[2], qe[3]
    r00 = 1.0 - 2.0 * (q2 * q2 + q3 * q3)
    r01 = 2.0 * (q1 * q2 - q0 * q3)
    r02 = 2.0 * (q1 * q3 + q0 * q2)
    r10 = 2.0 * (q1 * q2 + q0 * q3)
    r11 = 1.0 - 2.0 * (q1 * q1 + q3 * q3)
    r12 = 2.0 * (q2 * q3 - q0 * q1)
    r20 = 2.0 * (q1 * q3 - q0 * q2)
    r21 = 2.0 * (q2 * q3 + q0 * q1)
    r22 = 1.0 - 2.0 * (q1 * q1 + q2 * q2)
    out[0] = r00 * v[0] + r10 * v[1] + r20 * v[2]
    out[1] = r01 * v[0] + r11 * v[1] + r21 * v[2]
    out[2] = r02 * v[0] + r12 * v[1] + r22 * v[2]


@njit(cache=True, nogil=True)
def closed_loop3(steps, dt, m, E, E2, EB, E2B, Bn, Gm, G2m, N, nw, Jw, Dt, Gw, Js, visc, coul,
                 cspeed, act_wheels, alloc, lim, Gp, umax, hmax, ctype, cp, Jeff, Jeff_inv,
                 err_mode, unit_sw, qref, wref, Tff, dist, renorm, x, q,
                 out_q, out_x, out_tc, out_tb, out_u, out_sat, out_S, status):
    """``steps`` controller samples of one run; states in ``x``, ``q`` (updated in place).

    cp (PID): kp, ki, kd, 1/T_t. cp (VSOFC): lam, lam0, a, d_star, H, Pi, delta_bar + eta,
    1/(1 - delta_B), tanh?, beta, compensator?, sigma, w0, feedforward?.
    Records at sample k the state at t_k and the torques held over [t_k, t_k+1).
    """
    n = x.shape[0]
    nc = 3 + nw
    h = dt / m
    wk = np.zeros((15, max(n, nc, 4)))
    c = np.zeros(nc)
    qe = np.empty(4)
    phi = np.empty(3)
    wr = np.empty(3)
    tf = np.empty(3)
    we = np.empty(3)
    uc = np.empty(3)
    T = np.empty(3)
    S = np.zeros(3)
    absS = np.zeros(3)
    sw = np.zeros(3)
    v = np.zeros(3)
    dv = np.zeros(3)
    u = np.zeros(max(nw, 1))
    integ = np.zeros(3)
    wb = np.zeros(3)
    gam = np.zeros(3)
    hw = np.zeros(max(nw, 1))
    if ctype == VSOFC:
        ew = math.exp(-cp[1] * dt)
        cw = (1.0 - ew) / cp[1]
        es = math.exp(-cp[11] * dt)
        cs = (1.0 - es) / cp[11]
        for i in range(3):
            wb[i] = cp[12]
    else:
        ew = cw = es = cs = 0.0
    for k in range(steps + 1):
        ok = True
        for i in range(n):
            out_x[k, i] = x[i]
            if not math.isfinite(x[i]):
                ok = False
        for i in range(4):
            out_q[k, i] = q[i]
            if not math.isfinite(q[i]):
                ok = False
        if not ok:
            status[0] = k
            return
        _error(q, qref[k], err_mode, qe, phi)
        _rot_t(qe, wref[k], wr)
        _rot_t(qe, Tff[k], tf)
        for i in range(3):
            we[i] = x[i] - wr[i]
        if ctype == PID:
            for i in range(3):
                uc[i] = -cp[0] * phi[i] + integ[i] - cp[2] * we[i]
                S[i] = math.nan
        else:
            comp = cp[10] > 0.5
            for i in range(3):
                S[i] = we[i] + cp[0] * phi[i]
            if unit_sw:
                sn = math.sqrt(S[0] * S[0] + S[1] * S[1] + S[2] * S[2])
                for i in range(3):
                    absS[i] = sn
                    v[i] = S[i] - gam[i] if comp else S[i]
                zn = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
                mag = 0.0
                if zn > 0.0:
                    mag = math.tanh(cp[9] * zn) if cp[8] > 0.5 else 1.0
                for i in range(3):
                    sw[i] = mag * v[i] / zn if zn > 0.0 else 0.0
            else:
                for i in range(3):
                    absS[i] = abs(S[i])
                    z = S[i] - gam[i] if comp else S[i]
                    if cp[8] > 0.5:
                        sw[i] = math.tanh(cp[9] * z)
                    else:
                        sw[i] = 1.0 if z > 0.0 else (-1.0 if z < 0.0 else 0.0)
            for i in range(3):
                kg = (cp[4] * wb[i] + cp[5] * absS[i] + cp[6]) * cp[7]
                v[i] = kg * sw[i] + (cp[11] * gam[i] if comp else 0.0)
            for i in range(3):
                uc[i] = cp[13] * tf[i] - (Jeff[i, 0] * v[0] + Jeff[i, 1] * v[1]
                                          + Jeff[i, 2] * v[2])
        if act_wheels:
            o = 3 + 2 * N
            for i in range(nw):
                hw[i] = x[o + i]
            hit = allocate_wheels(uc, Gp, umax, hmax, hw, dt, alloc, u[:nw])
            for i in range(3):
                acc = 0.0
                for j in range(nw):
                    acc -= Gw[i, j] * u[j]
                T[i] = acc
        else:
            hit = limit_body(uc, lim, alloc, T)
        for i in range(3):
            out_tc[k, i] = uc[i]
            out_tb[k, i] = T[i]
            out_S[k, i] = S[i]
        for i in range(nw):
            out_u[k, i] = u[i]
        out_sat[k] = hit
        if k == steps:
            return
        if ctype == PID:
            for i in range(3):
                integ[i] += dt * (-cp[1] * phi[i] + cp[3] * (T[i] - uc[i]))
        else:
            for i in range(3):
                wb[i] = ew * wb[i] + cw * (cp[2] * absS[i] + cp[3])
            if cp[10] > 0.5:
                for i in range(3):
                    dv[i] = T[i] - uc[i]
                for i in range(3):
                    gam[i] = es * gam[i] + cs * (Jeff_inv[i, 0] * dv[0] + Jeff_inv[i, 1] * dv[1]
                                                 + Jeff_inv[i, 2] * dv[2])
        for i in range(3):
            c[i] = T[i] + dist[k, i]
        for i in range(nw):
            c[3 + i] = u[i]
        for j in range(m):
            lawson_step(x, q, c, h, E, E2, EB, E2B, Bn, Gm, G2m, N, nw, Jw, Dt, Gw, Js, visc,
                        coul, cspeed, renorm, wk)
