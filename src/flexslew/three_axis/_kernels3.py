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

from flexslew._numba_cache import lock_index_writes

lock_index_writes()     # this file's cache index updates atomic between processes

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
def _affine(P, x, Gc, out, lo, hi):
    """``out = P x + Gc`` (Gc precomputed), for a propagator whose columns outside
    ``[lo, hi)`` are identity columns (``lo = 0``, ``hi = n``: the dense product).

    The linear part does not depend on the rigid rate or the wheel momenta (their columns of
    ``A`` are zero), so ``E`` and ``E2`` have identity columns there and only the elastic
    columns ``[3, 3 + 2N)`` need a product; :func:`structure` checks this exactly on the
    computed matrices. The terms are added in the dense loop's order (``x[i]`` where column
    ``i`` adds it, the exact zeros skipped), so the result equals the dense product bit for
    bit.
    """
    n = x.shape[0]
    for i in range(n):
        acc = Gc[i]
        if i < lo:
            acc += x[i]
        for j in range(lo, hi):
            acc += P[i, j] * x[j]
        if i >= hi:
            acc += x[i]
        out[i] = acc


@njit(cache=True, nogil=True)
def _addmul(out, a, Bm, k, nk, nr):
    """``out += a Bm k`` over the first ``nk`` channels (the others are zero: the wheel
    channels of ``k`` when no wheel has friction) and the first ``nr`` rows (the others are
    zero in those channels: the wheel momenta take no body torque)."""
    for i in range(nr):
        acc = 0.0
        for j in range(nk):
            acc += Bm[i, j] * k[j]
        out[i] += a * acc


def structure(P: dict, N: int, nw: int, friction: bool) -> tuple:
    """``((lo, hi), nk, nr, held)`` for the loop, from the propagators ``P``
    (``simulate.propagators``), each part checked exactly on the computed matrices:

    - ``(lo, hi)``: the elastic column range when ``E`` and ``E2`` are the identity outside it
      (else the dense ``(0, n)``);
    - ``nk``: the nonlinear channels that can be non-zero (``3`` without friction, else
      ``3 + n_w``);
    - ``nr``: the rows of ``EB``, ``E2B``, ``Bn`` that are not zero in those channels (``hi``
      when the wheel rows are, else ``n``);
    - ``held``: ``G`` and ``G2`` have the torque channels on the first ``hi`` rows only and
      each wheel channel on its own wheel row only (:func:`held_input` then skips the zeros).

    Every skipped product is an exact zero, and the others are added in the dense loops'
    order, so the results equal the dense loops' bit for bit.
    """
    E, E2 = P["E"], P["E2"]
    n = E.shape[0]
    lo, hi = 3, 3 + 2 * N
    eye = np.eye(n)
    outside = np.r_[0:lo, hi:n]
    if not all(np.array_equal(M[:, outside], eye[:, outside]) for M in (E, E2)):
        return (0, n), 3 + nw, n, False
    nk = 3 + nw if friction else 3
    nr = hi if nk == 3 and all(not np.any(P[k][hi:, :3]) for k in ("EB", "E2B", "Bn")) else n
    held = True
    for k in ("G", "G2"):
        M = P[k]
        wheel = M[hi:, 3:]
        if np.any(M[:hi, 3:]) or np.any(M[hi:, :3]) or np.any(wheel - np.diag(np.diag(wheel))):
            held = False
    return (lo, hi), nk, nr, held


@njit(cache=True, nogil=True)
def held_input(c, Gm, G2m, g1, g2, held, hi):
    """``g1 = G c``, ``g2 = G2 c``: the held channels' exact contributions over ``h`` and
    ``h/2``, once per controller sample (the same for each of its sub-steps); with ``held``
    (:func:`structure`) only the non-zero entries: three torque channels on the first ``hi``
    rows, one wheel channel on each wheel row."""
    n, nc = Gm.shape
    for i in range(n):
        a1 = 0.0
        a2 = 0.0
        if not held:
            for j in range(nc):
                a1 += Gm[i, j] * c[j]
                a2 += G2m[i, j] * c[j]
        elif i < hi:
            for j in range(3):
                a1 += Gm[i, j] * c[j]
                a2 += G2m[i, j] * c[j]
        else:
            j = 3 + i - hi
            a1 += Gm[i, j] * c[j]
            a2 += G2m[i, j] * c[j]
        g1[i] = a1
        g2[i] = a2


@njit(cache=True, nogil=True)
def lawson_step(x, q, g1, g2, h, E, E2, EB, E2B, Bn, lo, hi, nk, nr, N, nw, Jw, Dt, Gw, Js,
                visc, coul, cspeed, renorm, wk):
    """One sub-step of Lawson RK4 of length ``h``, the held channels entering through
    ``g1 = G c`` and ``g2 = G2 c`` (:func:`held_input`); ``lo, hi, nk, nr`` from
    :func:`structure`. In place."""
    n = x.shape[0]
    nc = 3 + nw
    b1 = wk[2]
    b2 = wk[3]
    xs = wk[4]
    acc = wk[5]
    K1 = wk[6][:nc]
    K2 = wk[7][:nc]
    K3 = wk[8][:nc]
    K4 = wk[9][:nc]
    _affine(E, x, g1, b1, lo, hi)
    _affine(E2, x, g2, b2, lo, hi)
    Q1 = wk[10][:4]
    Q2 = wk[11][:4]
    Q3 = wk[12][:4]
    Q4 = wk[13][:4]
    qs = wk[14][:4]
    _nonlinear(x, N, nw, Jw, Dt, Gw, Js, visc, coul, cspeed, K1)
    _qdot(q, x, Q1)
    for i in range(n):
        xs[i] = b2[i]
    _addmul(xs, 0.5 * h, E2B, K1, nk, nr)
    for i in range(4):
        qs[i] = q[i] + 0.5 * h * Q1[i]
    _nonlinear(xs, N, nw, Jw, Dt, Gw, Js, visc, coul, cspeed, K2)
    _qdot(qs, xs, Q2)
    for i in range(n):
        xs[i] = b2[i]
    _addmul(xs, 0.5 * h, Bn, K2, nk, nr)
    for i in range(4):
        qs[i] = q[i] + 0.5 * h * Q2[i]
    _nonlinear(xs, N, nw, Jw, Dt, Gw, Js, visc, coul, cspeed, K3)
    _qdot(qs, xs, Q3)
    for i in range(n):
        xs[i] = b1[i]
    _addmul(xs, h, E2B, K3, nk, nr)
    for i in range(4):
        qs[i] = q[i] + h * Q3[i]
    _nonlinear(xs, N, nw, Jw, Dt, Gw, Js, visc, coul, cspeed, K4)
    _qdot(qs, xs, Q4)
    for j in range(nc):
        K2[j] += K3[j]
    for i in range(n):
        acc[i] = 0.0
    _addmul(acc, 1.0, EB, K1, nk, nr)
    _addmul(acc, 2.0, E2B, K2, nk, nr)
    _addmul(acc, 1.0, Bn, K4, nk, nr)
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
def closed_loop3(steps, dt, m, E, E2, EB, E2B, Bn, Gm, G2m, lo, hi, nk, nr, held, N, nw, Jw,
                 Dt, Gw, Js, visc, coul, cspeed, act_wheels, alloc, lim, Gp, umax, hmax, ctype, cp, Jeff, Jeff_inv,
                 err_mode, unit_sw, qref, wref, Tff, dist, renorm, x, q,
                 out_q, out_x, out_tc, out_tb, out_u, out_sat, out_S, status):
    """``steps`` controller samples of one run; states in ``x``, ``q`` (updated in place).

    cp (PID): kp, ki, kd, 1/T_t. cp (VSOFC): lam, lam0, a, d_star, H, Pi, delta_bar + eta,
    1/(1 - delta_B), tanh?, beta, compensator?, sigma, w0, feedforward?.
    Records at sample k the state at t_k and the torques held over [t_k, t_k+1).
    ``lo, hi, nk, nr, held``: the propagators' structure (:func:`structure`).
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
        held_input(c, Gm, G2m, wk[0], wk[1], held, hi)
        for j in range(m):
            lawson_step(x, q, wk[0], wk[1], h, E, E2, EB, E2B, Bn, lo, hi, nk, nr, N, nw, Jw,
                        Dt, Gw, Js, visc, coul, cspeed, renorm, wk)


@njit(cache=True, nogil=True)
def metrics3(out_q, eta, eta_rate, hw, w, qf, out_u, out_sat, out_tb, tolerance, i0, dt, out):
    """The metrics of one recorded run into ``out`` (``METRIC_KEYS3`` order), compiled (no GIL):
    the eigen-axis pointing error ``2 atan2(|v|, |s|)`` of ``(s, v) = q_f* (x) q_k``, the
    settling time (after the last sample above ``tolerance``; NaN if that is the last), the
    vibration energy ``eta'^T eta' + eta^T Omega^2 eta`` from sample ``i0`` on, the peaks of the
    wheel torques, momenta and body torque, the share of samples at which a limit acted. The
    sums run in NumPy's order for these lengths (sequential), so they equal
    :meth:`Result3.pointing_error` etc. to the last bit but for ``atan2``'s own rounding."""
    K = out_q.shape[0]
    a0 = qf[0]
    a1 = -qf[1]
    a2 = -qf[2]
    a3 = -qf[3]
    last_out = -1
    peak_err = 0.0
    err = 0.0
    E_peak = -1.0
    E_res = -1.0
    u_peak = 0.0
    h_peak = 0.0
    sat = 0.0
    tb_peak = 0.0
    N = eta.shape[1]
    nw = hw.shape[1]
    for k in range(K):
        b0 = out_q[k, 0]
        b1 = out_q[k, 1]
        b2 = out_q[k, 2]
        b3 = out_q[k, 3]
        r0 = a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3
        r1 = a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2
        r2 = a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1
        r3 = a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0
        err = 2.0 * math.atan2(math.sqrt(r1 * r1 + r2 * r2 + r3 * r3), abs(r0))
        if err > tolerance:
            last_out = k
        if err > peak_err or k == 0:
            peak_err = err
        e1 = 0.0
        e2 = 0.0
        for i in range(N):
            v = eta_rate[k, i]
            e1 += v * v
            p = eta[k, i] * w[i]
            e2 += p * p
        E = e1 + e2
        if E > E_peak or k == 0:
            E_peak = E
        if k >= i0 and (E > E_res or k == i0):
            E_res = E
        for i in range(nw):
            au = abs(out_u[k, i])
            if au > u_peak:
                u_peak = au
            ah = abs(hw[k, i])
            if ah > h_peak:
                h_peak = ah
        if out_sat[k] != 0:
            sat += 1.0
        t = math.sqrt(out_tb[k, 0] * out_tb[k, 0] + out_tb[k, 1] * out_tb[k, 1]
                      + out_tb[k, 2] * out_tb[k, 2])
        if t > tb_peak or k == 0:
            tb_peak = t
    if last_out < 0:
        out[0] = 0.0
    elif last_out == K - 1:
        out[0] = math.nan
    else:
        out[0] = (last_out + 1) * dt
    out[1] = err
    out[2] = peak_err
    out[3] = E_res if i0 < K else math.nan
    out[4] = E_peak
    out[5] = u_peak if nw > 0 else math.nan
    out[6] = h_peak if nw > 0 else math.nan
    out[7] = sat / K
    out[8] = tb_peak
