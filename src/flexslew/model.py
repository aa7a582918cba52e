"""The flexible spacecraft: a rigid hub with two flexible appendages (paper Sec. 2, Eqs. 1-4).

Generalised coordinates ``z = [theta, q_1 ... q_N]``::

    J theta'' + delta^T q''                  = T + d      (2a)
    delta theta'' + M_qq q'' + C_qq q' + K_qq q = 0        (2b)

or ``M z'' + C z' + K z = b (T + d)`` (Eq. 3), and in state space ``x = [z; z']``,
``x' = A x + B (T + d)`` (Eq. 4), outputs ``y = [theta, theta']``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ._validate import _short, as_float, as_int, as_matrix, as_vector
from .errors import ModelError

__all__ = ["FlexibleSpacecraft", "PAPER_FREQUENCIES", "PAPER_DAMPING"]

#: The five elastic frequencies of the paper, Sec. 4 (rad/s), read as cantilever frequencies.
PAPER_FREQUENCIES = (3.161, 16.954, 47.233, 94.557, 153.003)
#: The paper's damping ratio, the same for every mode (Sec. 4).
PAPER_DAMPING = 0.004
#: Hub inertia (kg m^2) and couplings (sqrt(kg) m) of the default set, derived in docs/model.md:
#: J_hub = 1.75 rho L^3 with two uniform clamped beams, L = 2 m, rho = 1.551 kg/m,
#: EI = 0.5919 rho L^4, no hub radius, no tip mass; couplings of the mass-normalised
#: cantilever modes (checked against the assumed-modes builder in tests/test_model.py).
PAPER_J = 29.986
PAPER_COUPLING = (2.833643, 0.45216074, 0.16148431, 0.08240673, 0.04985067)


def _freeze(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


class FlexibleSpacecraft:
    """Rigid hub + flexible appendages with any number of elastic modes.

    Parameters
    ----------
    J : float
        Total moment of inertia about the slew axis, kg m^2 (hub plus appendages, Eq. 2).
    coupling : array_like, shape (N,)
        Rigid-elastic coupling ``delta`` (the paper's ``M_theta q``), sqrt(kg) m for
        mass-normalised modes.
    frequencies : array_like, shape (N,), optional
        Constrained (cantilever) natural frequencies, rad/s: ``K_qq = diag(omega^2)``,
        ``M_qq = I``.
    damping : float or array_like, shape (N,), optional
        Modal damping ratios in [0, 1): ``C_qq = diag(2 zeta omega)``. Default 0.
    M_qq, C_qq, K_qq : array_like, shape (N, N), keyword-only, optional
        General symmetric modal matrices, instead of ``frequencies``/``damping``.
    name : str, keyword-only
        A label for reports.

    Raises
    ------
    ModelError
        For non-finite numbers, frequencies <= 0, damping outside [0, 1), mismatched lengths,
        asymmetric or indefinite matrices, or ``J <= delta^T M_qq^-1 delta``.

    See Also
    --------
    flexslew.appendage.from_appendages : the plant from the appendage's properties.

    Notes
    -----
    Paper Eqs. 2-3: ``M z'' + C z' + K z = b (T + d)``, ``M = [[J, delta^T], [delta, M_qq]]``.
    ``M`` must be positive definite, i.e. ``J > delta^T M_qq^{-1} delta``. With no couplings
    (``coupling=[]``) the plant is a rigid body.

    Examples
    --------
    >>> sc = FlexibleSpacecraft(30.0, [2.8, 0.45], [3.161, 16.954], 0.004)
    >>> sc.n_modes, round(sc.nominal_input_gain(), 5)
    (2, 0.04554)
    """

    def __init__(self, J, coupling, frequencies=None, damping=None, *, M_qq=None, C_qq=None,
                 K_qq=None, name: str = "spacecraft"):
        self.name = str(name)
        J = as_float("J", J, error=ModelError, positive=True,
                     hint="J is the total hub + appendage inertia in kg m^2")
        delta = as_vector("coupling", coupling, error=ModelError)
        n = delta.size
        if frequencies is not None:
            if K_qq is not None or M_qq is not None:
                raise ModelError("frequencies and K_qq/M_qq were both given: pass modal data "
                                 "(frequencies, damping) or matrices (M_qq, C_qq, K_qq), not both")
            omega = as_vector("frequencies", frequencies, error=ModelError, length=n,
                              hint="one frequency per coupling entry")
            bad = np.flatnonzero(omega <= 0)
            if bad.size:
                i = int(bad[0])
                raise ModelError(f"frequencies[{i}] = {omega[i]}: must be > 0 rad/s; elastic "
                                 f"modes have positive natural frequencies (the rigid mode is "
                                 f"implicit)")
            if damping is None:
                zeta = np.zeros(n)
            else:
                zeta = np.atleast_1d(as_vector("damping", damping, error=ModelError))
                bad = np.flatnonzero((zeta < 0) | (zeta >= 1))
                if bad.size:
                    i = int(bad[0])
                    raise ModelError(f"damping[{i}] = {zeta[i]}: must be in [0, 1) (an "
                                     f"underdamped mode); pass a damping ratio, not a percentage")
                if zeta.size == 1:
                    zeta = np.full(n, float(zeta[0]))
                if zeta.size != n:
                    raise ModelError(f"damping: has {zeta.size} entries, expected 1 or {n} "
                                     f"(one per mode)")
            bad = np.flatnonzero((zeta < 0) | (zeta >= 1))
            if bad.size:
                i = int(bad[0])
                raise ModelError(f"damping[{i}] = {zeta[i]}: must be in [0, 1) (an underdamped "
                                 f"mode); pass a damping ratio, not a percentage")
            if C_qq is not None:
                raise ModelError("frequencies and C_qq were both given: with modal data pass "
                                 "damping ratios; with matrices pass M_qq, C_qq, K_qq")
            Mqq = np.eye(n)
            with np.errstate(over="ignore", under="ignore"):
                w2 = omega ** 2
            bad = np.flatnonzero(~np.isfinite(w2) | (w2 <= 0))
            if bad.size:
                i = int(bad[0])
                raise ModelError(f"frequencies[{i}] = {omega[i]}: omega^2 = {w2[i]} leaves the "
                                 f"floating-point range (stiffness K_qq = diag(omega^2)); give "
                                 f"the frequency in rad/s, between 1e-150 and 1e150")
            Kqq = np.diag(w2)
            Cqq = np.diag(2.0 * zeta * omega)
        elif n == 0 and K_qq is None and M_qq is None and C_qq is None and damping is None:
            Mqq = Kqq = Cqq = np.zeros((0, 0))            # a rigid body
        else:
            if K_qq is None:
                raise ModelError("frequencies or K_qq is required: give the modal frequencies "
                                 "in rad/s, or the stiffness matrix K_qq")
            if damping is not None:
                raise ModelError("damping ratios need frequencies; with matrices pass C_qq")
            Kqq = as_matrix("K_qq", K_qq, n, error=ModelError, symmetric=True)
            Mqq = np.eye(n) if M_qq is None else as_matrix("M_qq", M_qq, n, error=ModelError,
                                                            symmetric=True)
            Cqq = np.zeros((n, n)) if C_qq is None else as_matrix("C_qq", C_qq, n,
                                                                   error=ModelError,
                                                                   symmetric=True)
            _check_pd("M_qq", Mqq)
            _check_pd("K_qq", Kqq)
            # relative to C_qq's own size (eigvalsh's rounding is ~n eps |C|): an absolute
            # floor let a small indefinite C_qq through (a negative damping ratio)
            low = float(np.min(np.linalg.eigvalsh(Cqq))) if n else 0.0
            if low < -1e-12 * np.abs(Cqq).max():
                raise ModelError(f"C_qq: must be positive semi-definite (damping dissipates "
                                 f"energy); its smallest eigenvalue is {low:.6g}")
        with np.errstate(all="ignore"):
            margin = J - float(delta @ np.linalg.solve(Mqq, delta)) if n else J
        if np.isnan(margin):
            raise ModelError(f"coupling = {_short(delta.tolist())}: delta^T M_qq^-1 delta is not "
                             f"finite; give couplings in sqrt(kg) m of a realistic size")
        if not margin > 1e-12 * J:
            raise ModelError(
                f"J = {J}: the mass matrix M is not positive definite, J must exceed "
                f"delta^T M_qq^-1 delta = {J - margin:.6g}; increase J or reduce the couplings")
        self._J = J
        self._delta = _freeze(delta)
        self._Mqq = _freeze(Mqq)
        self._Cqq = _freeze(Cqq)
        self._Kqq = _freeze(Kqq)
        self._check_derived()

    def _check_derived(self) -> None:
        """Refuse data whose derived quantities leave the float range (Eq. 4 with huge or tiny
        inertias, couplings or frequencies): the state matrices, ``b_hat`` and the free modes
        must be finite, else every later step (ZOH, Cholesky, controller) would fail."""
        try:
            with np.errstate(all="ignore"):
                Minv = np.linalg.inv(self.M)
                A, B, _, _ = self._state_space(Minv)
                g = self.nominal_input_gain()
                # an inverse that does not invert (M numerically singular, e.g. J = 1e-300)
                # gives finite but wrong state matrices: check M^-1 M = I
                inv_err = np.max(np.abs(Minv @ self.M - np.eye(self.n_modes + 1)))
            ok = (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and np.isfinite(g) and g > 0
                  and inv_err <= 1e-6)
        except np.linalg.LinAlgError:
            ok = False
        if not ok:
            raise ModelError(
                f"J = {self._J:.6g}, coupling, frequencies: the state matrices of Eq. 4 (M^-1 K, "
                f"M^-1 b) are not finite or M is numerically singular (|M^-1 M - I| > 1e-6), or "
                f"b_hat is not positive; the data leave "
                f"the floating-point range, give J in kg m^2, couplings in sqrt(kg) m and "
                f"frequencies in rad/s of realistic sizes")

    # --- construction -------------------------------------------------------------------
    @classmethod
    def paper(cls, n_modes: int = 5) -> "FlexibleSpacecraft":
        """The paper's five modes (Sec. 4) with the project's documented J and couplings.

        Parameters
        ----------
        n_modes : int, default: 5
            Keep the first ``n_modes`` (1..5).

        Notes
        -----
        Paper Sec. 4, Eq. 2b read with ``K_qq = diag(omega^2)`` of the paper's frequencies.
        ``J = 29.986 kg m^2`` and ``delta`` come from the hub and beams of
        :func:`flexslew.appendage.paper_appendage` (derivation in docs/model.md).
        """
        n_modes = as_int("n_modes", n_modes, error=ModelError, lo=1, hi=5,
                         hint="the paper gives 5 modes, choose 1..5")
        return cls(PAPER_J, PAPER_COUPLING[:n_modes], PAPER_FREQUENCIES[:n_modes],
                   PAPER_DAMPING, name="paper")

    @classmethod
    def from_appendages(cls, J_hub, appendage, **options) -> "FlexibleSpacecraft":
        """Assumed-modes plant from the hub inertia and appendage properties (Eq. 2).

        Delegates to :func:`flexslew.appendage.from_appendages`; see it for the options
        (``n_functions``, ``basis``, ``n_modes``, ``damping``, ...).
        """
        from .appendage import from_appendages
        return from_appendages(J_hub, appendage, **options)

    # --- data ---------------------------------------------------------------------------
    @property
    def J(self) -> float:
        return self._J

    @property
    def coupling(self) -> np.ndarray:
        return self._delta

    @property
    def M_qq(self) -> np.ndarray:
        return self._Mqq

    @property
    def C_qq(self) -> np.ndarray:
        return self._Cqq

    @property
    def K_qq(self) -> np.ndarray:
        return self._Kqq

    @property
    def n_modes(self) -> int:
        return int(self._delta.size)

    # is_modal, frequencies and damping are computed once per plant (its data are read-only):
    # a campaign derives every sample's true plant from them (``perturbed``)
    @cached_property
    def is_modal(self) -> bool:
        """True when ``M_qq = I`` and ``K_qq``, ``C_qq`` are diagonal (modal data)."""
        off = lambda a: np.abs(a - np.diag(np.diag(a))).max(initial=0.0)  # noqa: E731
        return bool(np.allclose(self._Mqq, np.eye(self.n_modes), atol=1e-12)
                    and off(self._Kqq) == 0 and off(self._Cqq) == 0)

    @property
    def frequencies(self) -> np.ndarray:
        """Constrained (cantilever) natural frequencies, rad/s, from ``K_qq, M_qq``."""
        return self._frequencies.copy()

    @cached_property
    def _frequencies(self) -> np.ndarray:
        if self.is_modal:
            return _freeze(np.sqrt(np.diag(self._Kqq)))
        from scipy.linalg import eigh
        # inverted (M v = omega^-2 K v): full relative accuracy for the low modes
        mu = eigh(self._Mqq, self._Kqq, eigvals_only=True)[::-1]
        return _freeze(1.0 / np.sqrt(mu))

    @property
    def damping(self) -> np.ndarray:
        """Modal damping ratios ``C_ii / (2 omega_i)`` (exact for modal data)."""
        return self._damping.copy()

    @cached_property
    def _damping(self) -> np.ndarray:
        w = np.sqrt(np.diag(self._Kqq) / np.diag(self._Mqq))
        return _freeze(np.diag(self._Cqq) / (2.0 * w * np.diag(self._Mqq)))

    @cached_property
    def M(self) -> np.ndarray:
        """Mass matrix ``[[J, delta^T], [delta, M_qq]]`` (Eq. 3)."""
        n = self.n_modes
        M = np.empty((n + 1, n + 1))
        M[0, 0] = self._J
        M[0, 1:] = self._delta
        M[1:, 0] = self._delta
        M[1:, 1:] = self._Mqq
        return _freeze(M)

    @cached_property
    def C(self) -> np.ndarray:
        """Damping matrix ``diag(0, C_qq)`` (Eq. 3)."""
        C = np.zeros((self.n_modes + 1,) * 2)
        C[1:, 1:] = self._Cqq
        return _freeze(C)

    @cached_property
    def K(self) -> np.ndarray:
        """Stiffness matrix ``diag(0, K_qq)`` (Eq. 3)."""
        K = np.zeros((self.n_modes + 1,) * 2)
        K[1:, 1:] = self._Kqq
        return _freeze(K)

    @cached_property
    def b(self) -> np.ndarray:
        """Input vector ``[1, 0, ..., 0]`` (Eq. 3): the torque acts on the hub."""
        b = np.zeros(self.n_modes + 1)
        b[0] = 1.0
        return _freeze(b)

    # --- state space --------------------------------------------------------------------
    def state_space(self):
        """``(A, B, C, D)`` of Eq. 4 for ``x = [theta, q, theta', q']``, ``u = T + d``.

        Returns
        -------
        A : ndarray, shape (2N + 2, 2N + 2)
        B : ndarray, shape (2N + 2, 1)
        C : ndarray, shape (2, 2N + 2)
            Outputs ``y = [theta, theta']``.
        D : ndarray, shape (2, 1)

        Notes
        -----
        Paper Eq. 4: ``A = [[0, I], [-M^-1 K, -M^-1 C]]``, ``B = [0; M^-1 b]``.
        """
        return self._state_space(np.linalg.inv(self.M))

    def _state_space(self, Minv):
        n1 = self.n_modes + 1
        A = np.zeros((2 * n1, 2 * n1))
        A[:n1, n1:] = np.eye(n1)
        A[n1:, :n1] = -Minv @ self.K
        A[n1:, n1:] = -Minv @ self.C
        B = np.zeros((2 * n1, 1))
        B[n1:, 0] = Minv @ self.b
        Cout = np.zeros((2, 2 * n1))
        Cout[0, 0] = 1.0
        Cout[1, n1] = 1.0
        D = np.zeros((2, 1))
        return A, B, Cout, D

    def to_control(self):
        """The plant as a python-control ``StateSpace`` (inputs ``T``, outputs ``theta, theta'``)."""
        try:
            import control
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("to_control() needs python-control: pip install control") from exc
        A, B, C, D = self.state_space()
        return control.ss(A, B, C, D, inputs=["T"], outputs=["theta", "theta_rate"],
                          name=self.name)

    def nominal_input_gain(self) -> float:
        """``b_hat``: the (theta, T) entry of ``M^-1 b`` (SPEC Sec. 4), 1/(J - d^T M_qq^-1 d)."""
        return float(np.linalg.solve(self.M, self.b)[0])

    # --- derived models -----------------------------------------------------------------
    def truncated(self, n_modes: int) -> "FlexibleSpacecraft":
        """The model with its first ``n_modes`` elastic coordinates (the design model)."""
        n_modes = as_int("n_modes", n_modes, error=ModelError, lo=0, hi=self.n_modes,
                         hint=f"keep 0..{self.n_modes} of the plant's modes")
        if n_modes == 0:                                     # the rigid body
            return FlexibleSpacecraft(self._J, [], name=f"{self.name}[:0]")
        s = slice(0, n_modes)
        return FlexibleSpacecraft(self._J, self._delta[s], M_qq=self._Mqq[s, s],
                                  C_qq=self._Cqq[s, s], K_qq=self._Kqq[s, s],
                                  name=f"{self.name}[:{n_modes}]")

    def perturbed(self, *, frequencies=None, damping=None, J=None, coupling=None,
                  frequency_scale=None, coupling_scale=None, J_scale=None,
                  name: str | None = None) -> "FlexibleSpacecraft":
        """A true plant that differs from this nominal one (SPEC Sec. 6).

        Absolute values (``frequencies`` rad/s, ``damping``, ``J`` kg m^2, ``coupling``) replace
        the nominal ones; ``*_scale`` multiply them (scalar or per mode). Modal data only.
        """
        if not self.is_modal:
            raise ModelError("perturbed() needs modal data (M_qq = I, diagonal K_qq, C_qq)")
        n = self.n_modes
        w = self.frequencies if frequencies is None else as_vector(
            "frequencies", frequencies, error=ModelError, length=n, hint="one per mode, rad/s")
        z = self.damping if damping is None else damping
        Jv = self._J if J is None else as_float("J", J, error=ModelError, positive=True,
                                                hint="the total inertia in kg m^2")
        d = self._delta if coupling is None else as_vector(
            "coupling", coupling, error=ModelError, length=n, hint="one per mode")
        if frequency_scale is not None:
            with np.errstate(all="ignore"):
                w = w * _scale_of("frequency_scale", frequency_scale, n, positive=True)
            _scaled_finite("frequency_scale", w)
        if coupling_scale is not None:
            with np.errstate(all="ignore"):
                d = d * _scale_of("coupling_scale", coupling_scale, n)
            _scaled_finite("coupling_scale", d)
        if J_scale is not None:
            Jv = Jv * as_float("J_scale", J_scale, error=ModelError, positive=True,
                               hint="a multiplier of the nominal J")
            _scaled_finite("J_scale", Jv)
        if name is not None and not isinstance(name, str):
            raise ModelError(f"name = {_short(name)}: must be a string")
        return FlexibleSpacecraft(Jv, d, w, z, name=name or f"{self.name}~")

    def perturbed_stack(self, frequency_scale, damping, J_scale, coupling_scale):
        """The data of a batch of true plants ``perturbed(frequency_scale=, damping=, J_scale=,
        coupling_scale=)`` without building them (a campaign chunk needs only their matrices).

        ``frequency_scale``, ``damping``, ``coupling_scale`` ``(B, N)``, ``J_scale`` ``(B,)``.
        Returns ``J``, ``coupling`` and the stacks ``M, C, K, K_qq`` with the values each plant
        would hold (the same operations), and ``keys`` (each plant's ``_cache.plant_key``); or
        None when some plant is not clearly valid: the checks here are the constructor's made
        stricter (``J - delta^T delta > 1e-9 J``, ``|M^-1 M - I| <= 1e-8``, the state matrices
        below 1e300), so None means "build them one by one", which raises the constructor's
        own error if there is one.
        """
        if type(self) is not FlexibleSpacecraft or not self.is_modal:
            return None
        n = self.n_modes
        B = len(J_scale)
        with np.errstate(all="ignore"):
            w = self._frequencies[None, :] * frequency_scale
            d = self._delta[None, :] * coupling_scale
            J = self._J * J_scale
            z = np.asarray(damping, dtype=float)
            w2 = w ** 2
            c = 2.0 * z * w
            ok = (np.isfinite(w).all() and np.isfinite(d).all() and np.isfinite(J).all()
                  and np.isfinite(z).all() and np.isfinite(w2).all() and np.isfinite(c).all()
                  and (w > 0).all() and (w2 > 0).all() and (z >= 0).all() and (z < 1).all()
                  and (J > 0).all() and (J - (d * d).sum(axis=1) > 1e-9 * J).all())
        if not ok:
            return None
        n1 = n + 1
        i = np.arange(n)
        Kqq = np.zeros((B, n, n))
        Kqq[:, i, i] = w2
        Cqq = np.zeros((B, n, n))
        Cqq[:, i, i] = c
        M = np.empty((B, n1, n1))
        M[:, 0, 0] = J
        M[:, 0, 1:] = d
        M[:, 1:, 0] = d
        M[:, 1:, 1:] = np.eye(n)        # perturbed() builds modal data: M_qq = I exactly
        C = np.zeros((B, n1, n1))
        C[:, 1:, 1:] = Cqq
        K = np.zeros((B, n1, n1))
        K[:, 1:, 1:] = Kqq
        try:
            with np.errstate(all="ignore"):
                Minv = np.linalg.inv(M)
                big = max(np.abs(Minv @ K).max(initial=0.0), np.abs(Minv @ C).max(initial=0.0),
                          np.abs(Minv).max())
                inv_err = np.abs(Minv @ M - np.eye(n1)).max()
        except np.linalg.LinAlgError:
            return None
        if not (big < 1e300 and inv_err <= 1e-8 and (Minv[:, 0, 0] > 0).all()):
            return None
        from ._cache import plant_data_key
        eye = np.eye(n)
        keys = [plant_data_key(J[j], d[j], eye, Cqq[j], Kqq[j]) for j in range(B)]
        return dict(J=J, coupling=d, M=M, C=C, K=K, K_qq=Kqq, keys=keys)

    def unconstrained_modes(self):
        """Free-free (unconstrained) elastic modes from ``K v = omega^2 M v``.

        Returns ``(frequencies, shapes)``: frequencies in rad/s (rigid mode excluded),
        ascending, and the mass-normalised shapes ``v`` (``v^T M v = I``) as columns, shape
        ``(N + 1, N)`` over ``z = [theta, q]``.

        Notes
        -----
        Eqs. 2-3 with ``T = 0``: eliminating ``theta'' = -delta^T q'' / J`` leaves
        ``(M_qq - delta delta^T / J) q'' + K_qq q = 0`` (positive definite exactly when ``M``
        is). It is solved inverted, ``M_s q = omega^-2 K_qq q``, so the low modes are the
        dominant eigenvalues and keep full relative accuracy even when ``K_qq`` spans many
        decades (stiff Ritz models). ``theta = -delta^T q / J``.
        """
        from scipy.linalg import eigh
        n = self.n_modes
        if n == 0:
            return np.zeros(0), np.zeros((1, 0))
        Ms = self._Mqq - np.outer(self._delta, self._delta) / self._J
        try:
            with np.errstate(all="ignore"):
                mu, Q = eigh(0.5 * (Ms + Ms.T), self._Kqq)
        except np.linalg.LinAlgError:
            mu, Q = np.full(n, np.nan), np.full((n, n), np.nan)
        mu, Q = mu[::-1], Q[:, ::-1]                 # descending 1/omega^2 = ascending omega
        if not (np.all(np.isfinite(mu)) and mu[-1] > 0):
            raise ModelError(
                f"{self!r}: the free-free modes cannot be computed to accuracy (1/omega^2 = "
                f"{mu[-1]:.3g}, not a positive number): the constrained frequencies span "
                f"{np.ptp(np.log10(np.diag(self._Kqq))) / 2:.3g} decades with strong coupling; "
                f"drop the stiffest modes (plant.truncated) or give frequencies of a "
                f"realistic range")
        Q = Q / np.sqrt(mu)                          # Q^T K Q = 1/mu  ->  Q^T Ms Q = I
        theta = -(self._delta @ Q) / self._J
        return 1.0 / np.sqrt(mu), np.vstack([theta[None, :], Q])

    def participation(self) -> np.ndarray:
        """Rigid-elastic participation ``delta_i^2 / (J m_ii)`` of each constrained mode.

        The share of the hub inertia that mode ``i`` carries; their sum is below 1 exactly when
        ``M`` is positive definite (for modal data).
        """
        return self._delta ** 2 / (self._J * np.diag(self._Mqq))

    # --- value semantics ----------------------------------------------------------------
    def __eq__(self, other):
        if not isinstance(other, FlexibleSpacecraft):
            return NotImplemented
        return (self._J == other._J and self.n_modes == other.n_modes
                and all(np.array_equal(a, b) for a, b in
                        [(self._delta, other._delta), (self._Mqq, other._Mqq),
                         (self._Cqq, other._Cqq), (self._Kqq, other._Kqq)]))

    def __hash__(self):
        return hash((self._J, self._delta.tobytes(), self._Kqq.tobytes(), self._Cqq.tobytes()))

    def __repr__(self):
        if self.is_modal:
            w = ", ".join(f"{x:.4g}" for x in self.frequencies)
            return (f"FlexibleSpacecraft(J={self._J:.6g}, n_modes={self.n_modes}, "
                    f"frequencies=[{w}] rad/s)")
        return f"FlexibleSpacecraft(J={self._J:.6g}, n_modes={self.n_modes}, matrices)"

    def to_dict(self) -> dict:
        """Plain data: ``J``, ``coupling``, ``frequencies``, ``damping`` (modal) or matrices."""
        d = {"J": self._J, "coupling": self._delta.tolist()}
        if self.is_modal:
            d.update(frequencies=self.frequencies.tolist(), damping=self.damping.tolist())
        else:
            d.update(M_qq=self._Mqq.tolist(), C_qq=self._Cqq.tolist(), K_qq=self._Kqq.tolist())
        return d


def _scale_of(name: str, value, n: int, *, positive: bool = False) -> np.ndarray:
    what = {"frequency_scale": "frequencies", "coupling_scale": "couplings"}.get(name, "value")
    """A multiplier: one value for every mode or one per mode."""
    v = as_vector(name, value, error=ModelError, hint="a multiplier of the nominal value, one "
                  "for all modes or one per mode")
    if v.size not in (1, n):
        raise ModelError(f"{name}: has {v.size} entries, expected 1 or {n} (one per mode)")
    if positive and np.any(v <= 0):
        i = int(np.flatnonzero(v <= 0)[0])
        raise ModelError(f"{name}[{i}] = {v[i]}: must be > 0 (a multiplier of the nominal "
                         f"{what})")
    return v


def _scaled_finite(name: str, value) -> None:
    with np.errstate(all="ignore"):
        ok = np.all(np.isfinite(np.asarray(value, dtype=float)))
    if not ok:
        raise ModelError(f"{name}: the scaled value overflows ({_short(value)}); give a "
                         f"multiplier of a realistic size")


def _check_pd(name: str, a: np.ndarray) -> None:
    if a.size == 0:
        return
    ev = np.linalg.eigvalsh(a)
    if not ev.min() > 0:
        raise ModelError(f"{name}: must be positive definite, smallest eigenvalue is "
                         f"{ev.min():.6g}; check the assembly of {name}")
