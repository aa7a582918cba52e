"""Exact zero-order-hold discretisation of the plant in real modal (block-diagonal) coordinates.

``x = T xi``: ``xi = [eta_0, eta_0', c_1, c_1', ...]`` where ``eta_0`` is the rigid-body mode
(a double integrator) and each elastic pair ``c_i`` is the real form of one complex pole pair of
the damped elastic subsystem. In these coordinates the ZOH update ``xi+ = Phi xi + Gam u`` is
block diagonal (2x2 blocks): a handful of flops per mode instead of a dense 12x12 product.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ._cache import LRU, frozen, plant_key
from ._validate import as_float
from .errors import SimulationError
from .model import FlexibleSpacecraft

#: Below this ``|lambda dt|`` the block input integral uses its Taylor series (see _block_zoh).
SERIES_BELOW = 1e-5


@dataclass(frozen=True)
class ModalZOH:
    """The exact sampled plant. Arrays are plain NumPy; see module docstring."""

    dt: float
    Phi: np.ndarray     # (nb, 4) blocks [p00, p01, p10, p11]
    Gam: np.ndarray     # (2 nb,)
    T: np.ndarray       # (2 n1, 2 nb): x = T xi, x = [theta, q, theta', q']
    Cth: np.ndarray     # (2 nb,) theta = Cth . xi
    Crt: np.ndarray     # (2 nb,) theta' = Crt . xi
    Q: np.ndarray       # (2 nb, 2 nb) energy E = xi^T Q xi

    def dense(self):
        """``(Phi, Gam)`` of the dense ZOH update in the physical state ``x``."""
        nb = self.Phi.shape[0]
        P = np.zeros((2 * nb, 2 * nb))
        for b in range(nb):
            P[2 * b:2 * b + 2, 2 * b:2 * b + 2] = self.Phi[b].reshape(2, 2)
        Tinv = np.linalg.inv(self.T)
        return self.T @ P @ Tinv, self.T @ self.Gam


def check_sample_period(plant: FlexibleSpacecraft, dt: float) -> None:
    """Refuse a ``dt`` at or above the Nyquist limit of the fastest mode."""
    _check_nyquist(plant.unconstrained_modes()[0], dt)


def _check_nyquist(w: np.ndarray, dt: float) -> None:
    if w.size and w.max() * dt >= np.pi:
        i = int(np.argmax(w))
        raise SimulationError(
            f"dt = {dt} s is too coarse for mode {i + 1} ({w[i]:.4g} rad/s): a sampled controller "
            f"needs omega dt < pi, i.e. dt < {np.pi / w[i]:.4g} s; reduce dt or drop the mode")


def modal_zoh(plant: FlexibleSpacecraft, dt: float) -> ModalZOH:
    """Exact ZOH discretisation of ``plant`` at period ``dt`` in block-diagonal form.

    Raises ``SimulationError`` when ``dt`` is at or above the Nyquist limit of a mode, and when
    the sampled plant is not finite (the message names the plant data and ``dt``).
    """
    if not isinstance(plant, FlexibleSpacecraft):
        raise SimulationError(f"plant = {plant!r}: must be a FlexibleSpacecraft")
    dt = as_float("dt", dt, error=SimulationError, positive=True, hint="the sample period in s")
    try:
        with np.errstate(all="ignore"):
            z = _modal_zoh(plant, dt)
    except (np.linalg.LinAlgError, ValueError) as exc:
        if isinstance(exc, SimulationError):
            raise
        z = None
    if z is None or not all(np.all(np.isfinite(a)) for a in (z.Phi, z.Gam, z.T, z.Q)):
        raise SimulationError(
            f"the sampled plant (exact ZOH at dt = {dt} s) is not finite for {plant!r} "
            f"(J = {plant.J:.6g}, max |coupling| = {np.max(np.abs(plant.coupling), initial=0):.3g}): "
            f"the modal transformation leaves the floating-point range; give plant data of a "
            f"realistic size")
    return z


#: Exact ZOHs kept between runs (a ModalZOH is about 2 kB): see :func:`cached_modal_zoh`.
_ZOH_CACHE = LRU(256, "modal_zoh")


def cached_modal_zoh(plant: FlexibleSpacecraft, dt: float) -> ModalZOH:
    """:func:`modal_zoh`, kept in a bounded cache keyed on the plant's values and ``dt``.

    The returned object is shared between callers: its arrays are read-only. A plant of a
    subclass of ``FlexibleSpacecraft`` is not cached (it may compute its matrices differently).
    """
    key = plant_key(plant) if isinstance(plant, FlexibleSpacecraft) else None
    if key is not None:
        dt = as_float("dt", dt, error=SimulationError, positive=True,
                      hint="the sample period in s")
        key = (key, np.float64(dt).tobytes())

    def make():
        z = modal_zoh(plant, dt)
        for a in (z.Phi, z.Gam, z.T, z.Cth, z.Crt, z.Q):
            frozen(a)
        return z
    return _ZOH_CACHE.get(key, make)


def cached_zoh_stack(plants, dt: float) -> list:
    """:func:`cached_modal_zoh` of each plant of a batch (same mode count), the misses computed
    together (:func:`zoh_stack`: the same values bit for bit); equal plants are computed once.
    A batch the stack refuses (a plant whose ZOH fails) is done plant by plant, in order, so
    that the error is the one :func:`cached_modal_zoh` raises for the first failing plant."""
    keys = [plant_key(p) if isinstance(p, FlexibleSpacecraft) else None for p in plants]
    return cached_zoh_data(keys, lambda js: (np.stack([plants[j].M for j in js]),
                                             np.stack([plants[j].C for j in js]),
                                             np.stack([plants[j].K for j in js]),
                                             np.stack([plants[j].K_qq for j in js]),
                                             np.array([plants[j].J for j in js])),
                           dt, lambda: [cached_modal_zoh(p, dt) for p in plants])


class _NotCached(Exception):
    """A cache lookup that found nothing (raised by the lookup's ``make``: nothing stored)."""


def _not_cached():
    raise _NotCached


def cached_zoh_data(keys, data, dt: float, fallback) -> list:
    """The ZOHs of a batch given as plant data: ``keys[j]`` the :func:`plant_key` of plant
    ``j`` (None: not cached), ``data(js)`` the stacks ``(M, C, K, K_qq, J)`` of the plants
    ``js``; ``fallback()`` the list plant by plant (called when the stack fails: it raises
    the first plant's error)."""
    dtb = np.float64(dt).tobytes()
    keys = [None if k is None else (k, dtb) for k in keys]
    out = [None] * len(keys)
    todo: dict = {}                  # key (or the index, uncacheable) -> the indices it serves
    for j, k in enumerate(keys):
        try:
            out[j] = None if k is None else _ZOH_CACHE.get(k, _not_cached)
        except _NotCached:
            pass
        if out[j] is None:
            todo.setdefault(j if k is None else k, []).append(j)
    if not todo:
        return out
    try:
        with np.errstate(all="ignore"):
            st = zoh_stack(*data([js[0] for js in todo.values()]), dt)
        ok = all(np.all(np.isfinite(st[f])) for f in ("Phi", "Gam", "T", "Q"))
    except (np.linalg.LinAlgError, ValueError):
        ok = False
    if not ok:
        return fallback()
    for i, js in enumerate(todo.values()):
        z = ModalZOH(dt=float(dt), Phi=st["Phi"][i], Gam=st["Gam"][i], T=st["T"][i],
                     Cth=st["Cth"][i], Crt=st["Crt"][i], Q=st["Q"][i])
        for a in (z.Phi, z.Gam, z.T, z.Cth, z.Crt, z.Q):
            frozen(a)
        k = keys[js[0]]
        z = z if k is None else _ZOH_CACHE.get(k, lambda z=z: z)
        for j in js:
            out[j] = z
    return out


def input_columns(plant: FlexibleSpacecraft, dt: float, forces) -> np.ndarray:
    """The exact ZOH input columns ``(2 nb, m)`` of extra inputs, in the modal coordinates
    ``xi`` of :func:`modal_zoh` (the same decomposition, the same block formula).

    ``forces`` ``(n_modes + 1, m)``: the generalised force of each input per unit on
    ``[theta, q]`` (the hub torque is ``plant.b``; a piezo patch pair acts on ``q`` only,
    ``[0; B_q]``). The plant with these inputs, ``M x'' + C x' + K x = b u + F u_a``, is
    sampled exactly: ``xi+ = Phi xi + Gam u + G_a u_a`` with ``G_a`` returned here.
    """
    F = np.asarray(forces, dtype=float)
    n1 = plant.n_modes + 1
    if F.ndim != 2 or F.shape[0] != n1 or not np.all(np.isfinite(F)):
        raise SimulationError(f"forces: shape {F.shape}: must be finite, ({n1}, m) (one "
                              f"generalised-force column on [theta, q] per input)")
    dt = as_float("dt", dt, error=SimulationError, positive=True, hint="the sample period in s")
    with np.errstate(all="ignore"):
        return _modal_zoh(plant, dt, F)[1]


def _modal_zoh(plant: FlexibleSpacecraft, dt: float, forces=None):
    """The sampled plant (``ModalZOH``); with ``forces`` ``(n1, m)`` also the extra input
    columns ``(2 nb, m)``, as ``(zoh, columns)``. A stack of one (:func:`zoh_stack`)."""
    st = zoh_stack(plant.M[None], plant.C[None], plant.K[None], plant.K_qq[None],
                   np.array([plant.J]), dt, forces)
    z = ModalZOH(dt=dt, Phi=st["Phi"][0], Gam=st["Gam"][0], T=st["T"][0], Cth=st["Cth"][0],
                 Crt=st["Crt"][0], Q=st["Q"][0])
    return z if forces is None else (z, st["Gx"][0])


_LAPACK: dict = {}


def _lapack(name):
    """SciPy's LAPACK wrapper ``d<name>`` (float64), looked up once."""
    f = _LAPACK.get(name)
    if f is None:
        from scipy.linalg import get_lapack_funcs
        f = _LAPACK[name] = get_lapack_funcs(name, (np.zeros((1, 1)),))
    return f


def _eigh_pencil(K: np.ndarray, M: np.ndarray):
    """``scipy.linalg.eigh(K, M)``: the same LAPACK call (``dsygvd``, lower, vectors) with
    the same checks (ValueError for a non-finite input, LinAlgError when it fails)."""
    if not (np.isfinite(K).all() and np.isfinite(M).all()):
        raise ValueError("array must not contain infs or NaNs")
    w, v, info = _lapack("sygvd")(K, M, uplo="L", jobz="V", itype=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"eigh (sygvd) failed, info = {info}")
    return w, v


def _geev_lwork(n: int) -> int:
    """``dgeev``'s workspace size for ``n``, as ``scipy.linalg.eig`` asks for it (SciPy's
    private ``_compute_lwork``; on a SciPy without it, LAPACK's own query rounded up: the
    workspace can change the rounding of the result, not its correctness)."""
    try:
        from scipy.linalg.lapack import _compute_lwork
    except ImportError:                          # pragma: no cover (SciPy 1.17 has it)
        work, info = _lapack("geev_lwork")(n, compute_vl=0, compute_vr=1)
        if info != 0:
            raise np.linalg.LinAlgError(f"eig (geev) workspace query failed, info = {info}")
        return max(1, int(np.ceil(np.float64(work.real))))
    return _compute_lwork(_lapack("geev_lwork"), n, compute_vl=False, compute_vr=True)


def _eig_real(A: np.ndarray):
    """``(wr, wi, vr)`` of ``scipy.linalg.eig(A)``'s LAPACK call (``dgeev``, right vectors,
    SciPy's workspace size): ``w = wr + i wi``; for ``wi[p] > 0`` the vector of ``w[p]`` is
    ``vr[:, p] + i vr[:, p + 1]``."""
    if not np.isfinite(A).all():
        raise ValueError("array must not contain infs or NaNs")
    n = A.shape[0]
    lw = _LAPACK.get(("geev_lwork", n))
    if lw is None:
        lw = _LAPACK[("geev_lwork", n)] = _geev_lwork(n)
    wr, wi, _, vr, info = _lapack("geev")(A, lwork=lw, compute_vl=0, compute_vr=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"eig (geev) failed, info = {info}")
    return wr, wi, vr


def zoh_stack(M, C, K, K_qq, J, dt: float, forces=None) -> dict:
    """Exact ZOH of a stack of ``B`` plants (same mode count) in modal form (module docstring).

    ``M, C, K`` ``(B, n1, n1)`` (Eq. 3), ``K_qq`` ``(B, N, N)``, ``J`` ``(B,)``; the input is
    the hub torque (``b = e_0``). Returns ``Phi (B, nb, 4)``, ``Gam``, ``Cth``, ``Crt``
    ``(B, 2 nb)``, ``T (B, 2 n1, 2 nb)``, ``Q (B, 2 nb, 2 nb)`` and, with ``forces``
    ``(n1, m)``, ``Gx (B, 2 nb, m)``. Each plant's LAPACK and BLAS calls are the ones of a
    stack of one, on the same matrices; the elementwise block formulas (:func:`_block_zoh`)
    run over the whole stack. Raises as :func:`modal_zoh`'s inner step does (the first plant
    that fails).
    """
    B, n1, _ = M.shape
    N = n1 - 1
    nb = N + 1
    b = np.zeros(n1)
    b[0] = 1.0
    # each V[j] Fortran-ordered, as LAPACK returns it and as the column permutation keeps it
    # (the BLAS products below see the per-plant path's layout: their rounding depends on it)
    V = np.empty((B, n1, n1)).transpose(0, 2, 1)
    lam = np.empty((B, n1))
    for j in range(B):
        lam[j], V[j] = _eigh_pencil(K[j], M[j])
    V[...] = np.take_along_axis(V, np.argsort(lam, axis=1)[:, None, :], axis=2)
    V[:, :, 0] = 0.0
    V[:, 0, 0] = [1.0 / np.sqrt(x) for x in J]   # exact rigid mode: theta = 1/sqrt(J), q = 0
    VT = V.transpose(0, 2, 1)
    Lam = np.diagonal(VT @ K @ V, axis1=1, axis2=2)[:, 1:]
    wu = np.sqrt(np.clip(Lam, 0.0, None))           # the unconstrained frequencies
    if N and not (wu.max(axis=1) * dt < np.pi).all():
        for j in range(B):
            _check_nyquist(wu[j], dt)
    Ve = V[:, :, 1:]
    VeT = Ve.transpose(0, 2, 1)
    b0 = np.array([V[j, :, 0] @ b for j in range(B)])
    Phi = np.zeros((B, nb, 4))
    Gam = np.zeros((B, 2 * nb))
    T = np.zeros((B, 2 * n1, 2 * nb))
    # rigid block: eta0'' = b0 u
    Phi[:, 0] = [1.0, dt, 0.0, 1.0]
    Gam[:, 0] = b0 * dt * dt / 2.0
    Gam[:, 1] = b0 * dt
    m = 0 if forces is None else forces.shape[1]
    Gx = np.zeros((B, 2 * nb, m))
    for a in range(m):                    # each extra input: the same formulas as b's
        f0 = np.array([V[j, :, 0] @ forces[:, a] for j in range(B)])
        Gx[:, 0, a] = f0 * dt * dt / 2.0
        Gx[:, 1, a] = f0 * dt
    T[:, :n1, 0] = V[:, :, 0]
    T[:, n1:, 1] = V[:, :, 0]
    if N:
        Ce = VeT @ C @ Ve
        Ae = np.zeros((B, 2 * N, 2 * N))
        Ae[:, :N, N:] = np.eye(N)
        D = np.zeros((B, N, N))
        D[:, np.arange(N), np.arange(N)] = Lam
        Ae[:, N:, :N] = -D                   # -diag(Lam): -0.0 off the diagonal
        Ae[:, N:, N:] = -Ce
        alpha = np.empty((B, N))
        beta = np.empty((B, N))
        W = np.empty((B, 2 * N, N), dtype=complex)   # the eigenvectors of w[pos], as eig's
        for j in range(B):
            wr, wi, vr = _eig_real(Ae[j])
            pos = np.flatnonzero(wi > 0)
            if pos.size != N:
                raise SimulationError("the plant has an overdamped elastic mode: flexslew needs "
                                      "underdamped modes (damping < 1 in every mode)")
            pos = pos[np.argsort(wi[pos])]
            W[j].real = vr[:, pos]
            W[j].imag = vr[:, pos + 1]
            alpha[j] = wr[pos] + 0.0      # eig's w = wr + 1j wi: a -0.0 real part reads +0.0
            beta[j] = wi[pos]
        # fix each vector's complex phase for a tidy basis (its largest entry made 1)
        piv = np.take_along_axis(W, np.argmax(np.abs(W), axis=1)[:, None, :], axis=1)
        W = W / piv
        Te = np.empty((B, 2 * N, 2 * N))
        Te[:, :, 0::2] = W.real
        Te[:, :, 1::2] = W.imag
        Be = np.zeros((B, 2 * N, 1))
        Be[:, N:, 0] = VeT @ b
        g = np.linalg.solve(Te, Be)[:, :, 0]
        Phi[:, 1:], Gam[:, 2:] = _block_zoh_stack(alpha, beta, g, dt)
        for a in range(m):
            Bx = np.zeros((B, 2 * N, 1))
            Bx[:, N:, 0] = VeT @ forces[:, a]
            Gx[:, 2:, a] = _block_zoh_stack(alpha, beta, np.linalg.solve(Te, Bx)[:, :, 0], dt)[1]
        T[:, :n1, 2:] = Ve @ Te[:, :N, :]
        T[:, n1:, 2:] = Ve @ Te[:, N:, :]
    Cth = T[:, 0].copy()
    Crt = T[:, n1].copy()
    Tq, Tqd = T[:, 1:n1], T[:, n1 + 1:]
    Q = Tqd.transpose(0, 2, 1) @ Tqd + Tq.transpose(0, 2, 1) @ K_qq @ Tq
    Q = 0.5 * (Q + Q.transpose(0, 2, 1))
    out = dict(Phi=Phi, Gam=Gam, T=T, Cth=Cth, Crt=Crt, Q=Q)
    if forces is not None:
        out["Gx"] = Gx
    return out


def _block_zoh_stack(alpha, beta, g, dt: float):
    """:func:`_block_zoh` of every block of a stack: ``alpha, beta`` ``(B, N)``, ``g``
    ``(B, 2 N)`` -> ``phi (B, N, 4)``, ``gam (B, 2 N)``; the same operations elementwise
    (``sin(.) ** 2`` through the scalar power, as there), the series branch per block."""
    B, N = alpha.shape
    g0, g1 = g[:, 0::2], g[:, 1::2]
    ad, bd = alpha * dt, beta * dt
    ea = np.exp(ad)
    c, s = np.cos(bd), np.sin(bd)
    sh = np.sin(0.5 * beta * dt)
    cm1 = -2.0 * np.array([x ** 2 for x in sh.ravel().tolist()]).reshape(B, N)
    d = np.expm1(ad) * c + cm1
    e = ea * s
    phi = np.stack([ea * c, e, -e, ea * c], axis=-1)
    den = alpha * alpha + beta * beta
    v0 = d * g0 + e * g1
    v1 = -e * g0 + d * g1
    gam = np.empty((B, 2 * N))
    gam[:, 0::2] = (alpha * v0 - beta * v1) / den
    gam[:, 1::2] = (beta * v0 + alpha * v1) / den
    # the series branch (small |lambda dt| or alpha^2 + beta^2 out of range): per block, as
    # _block_zoh decides (|z| is Python's complex abs there: a margin of 2 here)
    near = (np.hypot(ad, bd) < 2.0 * SERIES_BELOW) | ~((1e-289 < den) & (den < 1e289))
    for j, i in zip(*np.nonzero(near)):
        phi[j, i], gam[j, 2 * i:2 * i + 2] = _block_zoh(float(alpha[j, i]), float(beta[j, i]),
                                                       g[j, 2 * i:2 * i + 2], dt)
    return phi, gam


def _block_zoh(alpha: float, beta: float, g: np.ndarray, dt: float):
    """Exact ZOH of ``c' = [[alpha, beta], [-beta, alpha]] c + g u`` over ``dt``.

    ``Phi = e^{alpha dt} R(beta dt)``, ``Gam = A^-1 (Phi - I) g``, with ``Phi - I`` formed from
    ``expm1`` and ``cos - 1 = -2 sin^2(./2)`` so that no digits cancel at small ``dt``.

    In complex form (``c0 + i c1``, ``lambda = alpha - i beta``) ``Gam = expm1(lambda dt) /
    lambda * g``: the rate form ``(e^{lambda dt} - 1) / lambda`` with its limit ``dt`` as
    ``lambda -> 0``. When ``|lambda dt| < SERIES_BELOW``, or when ``alpha^2 + beta^2`` would
    leave the float range, it is evaluated as ``dt * phi1(lambda dt)``, ``phi1(z) = (e^z -
    1)/z = sum z^k / (k+1)!`` (five terms: truncation below ``|z|^5 / 720``), which never divides
    by a tiny or huge ``lambda``.
    """
    z = complex(alpha * dt, -beta * dt)
    den = alpha * alpha + beta * beta
    if abs(z) < SERIES_BELOW or not 1e-290 < den < 1e290:
        ea = np.exp(alpha * dt)
        c, s = np.cos(beta * dt), np.sin(beta * dt)
        phi = np.array([ea * c, ea * s, -ea * s, ea * c])
        if abs(z) < SERIES_BELOW:
            p1 = 1.0 + z * (1.0 / 2.0 + z * (1.0 / 6.0 + z * (1.0 / 24.0 + z / 120.0)))
        else:   # |z| is not small: expm1(z) / z by the scaled complex division of Python
            e = complex(np.expm1(alpha * dt) * c - 2.0 * np.sin(0.5 * beta * dt) ** 2,
                        -ea * s)
            p1 = e / z
        w = dt * p1 * complex(g[0], g[1])
        return phi, np.array([w.real, w.imag])
    ea = np.exp(alpha * dt)
    c, s = np.cos(beta * dt), np.sin(beta * dt)
    cm1 = -2.0 * np.sin(0.5 * beta * dt) ** 2
    # Phi - I = [[ea c - 1, ea s], [-ea s, ea c - 1]],  ea c - 1 = expm1(alpha dt) c + (c - 1)
    d = np.expm1(alpha * dt) * c + cm1
    e = ea * s
    phi = np.array([ea * c, e, -e, ea * c])
    den = alpha * alpha + beta * beta
    # A^-1 = [[alpha, -beta], [beta, alpha]] / den;  (Phi - I) g = [d g0 + e g1, -e g0 + d g1]
    v0 = d * g[0] + e * g[1]
    v1 = -e * g[0] + d * g[1]
    gam = np.array([alpha * v0 - beta * v1, beta * v0 + alpha * v1]) / den
    return phi, gam


def dense_zoh(plant: FlexibleSpacecraft, dt: float):
    """Dense exact ZOH ``(Phi, Gam)`` of the physical state (the obviously-correct form)."""
    A, B, _, _ = plant.state_space()
    n = A.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = A * dt
    aug[:n, n] = B[:, 0] * dt
    E = expm(aug)
    return E[:n, :n], E[:n, n]
