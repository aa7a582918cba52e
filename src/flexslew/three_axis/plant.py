"""The three-axis flexible spacecraft (docs/three_axis.md, /shared/design/THREE_AXIS.md).

Hybrid coordinates: body rate ``omega`` (3, in B), mass-normalised elastic coordinates ``eta``
(N, ``M_etaeta = I``), constrained frequencies ``Omega = diag(omega_i)`` and damping
``Z = diag(zeta_i)``, rotational participation matrix ``Delta`` (N x 3), total inertia ``J``
(3 x 3, about the centre of mass, in B). The mass matrix is ``[[J, Delta^T], [Delta, I]]``.
"""

from __future__ import annotations

import csv
import io
import tomllib
from pathlib import Path

import numpy as np

from .._validate import _short, as_vector
from ..errors import ModelError
from ..model import FlexibleSpacecraft

__all__ = ["FlexibleSpacecraft3", "AXES"]

#: Principal axis names and their indices.
AXES = {"x": 0, "y": 1, "z": 2}


def _freeze(a) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


def _as_inertia(value) -> np.ndarray:
    try:
        J = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"J = {_short(value)}: must be a 3 x 3 matrix of real numbers (kg m^2)"
                         ) from None
    if J.shape != (3, 3):
        raise ModelError(f"J: has shape {J.shape}, expected (3, 3); give the inertia tensor "
                         f"of the whole spacecraft in kg m^2 (diag([Jx, Jy, Jz]) for principal "
                         f"axes)")
    if not np.all(np.isfinite(J)):
        i, j = np.argwhere(~np.isfinite(J))[0]
        raise ModelError(f"J[{i}, {j}] = {J[i, j]}: must be finite (kg m^2)")
    scale = float(np.abs(J).max())
    asym = float(np.abs(J - J.T).max())
    if asym > 1e-10 * max(scale, 1e-300):
        i, j = np.unravel_index(np.argmax(np.abs(J - J.T)), J.shape)
        raise ModelError(f"J: must be symmetric, J[{i}, {j}] = {J[i, j]} but J[{j}, {i}] = "
                         f"{J[j, i]}; an inertia tensor is symmetric (products of inertia "
                         f"appear twice)")
    J = 0.5 * (J + J.T)
    ev, V = np.linalg.eigh(J)
    if not ev[0] > 0:
        raise ModelError(f"J: must be positive definite, its smallest principal inertia is "
                         f"{ev[0]:.6g} kg m^2 about axis {np.round(V[:, 0], 6).tolist()}; "
                         f"check the signs of the products of inertia and the units (kg m^2)")
    tri = ev[0] + ev[1] - ev[2]
    if tri < -1e-9 * ev[2]:
        raise ModelError(f"J: principal inertias {ev.tolist()} violate the triangle inequality "
                         f"(J1 + J2 >= J3 for any rigid body); check the tensor")
    return J


class FlexibleSpacecraft3:
    """Rigid hub + flexible appendages, three axes: ``J`` (3 x 3), ``Delta`` (N x 3), modes.

    Parameters
    ----------
    J : array_like, shape (3, 3)
        Inertia of the whole undeformed spacecraft about its centre of mass, in the body frame,
        kg m^2 (wheels' transverse inertia included). Symmetric positive definite.
    participation : array_like, shape (N, 3)
        Rotational participation matrix ``Delta``, sqrt(kg) m: row i couples mode i to the three
        body axes (the single-axis ``coupling`` is one column).
    frequencies : array_like, shape (N,)
        Constrained (cantilever) frequencies, rad/s, > 0.
    damping : float or array_like, shape (N,), optional
        Damping ratios in [0, 1); default 0.
    name : str, keyword-only

    Raises
    ------
    ModelError
        Non-finite or mismatched data, ``J`` not symmetric positive definite, or the mass
        matrix ``[[J, Delta^T], [Delta, I]]`` not positive definite (``J - Delta^T Delta`` must
        be positive definite: the modes cannot carry more inertia than the spacecraft).

    Notes
    -----
    The hub's translation is not modelled (translational participation neglected).

    Examples
    --------
    >>> sc = FlexibleSpacecraft3(np.diag([40.0, 35.0, 30.0]), [[0.0, 0.0, 2.8]], [3.161], 0.004)
    >>> sc.n_modes
    1
    """

    def __init__(self, J, participation, frequencies, damping=None, *, name: str = "spacecraft"):
        self.name = str(name)
        J = _as_inertia(J)
        try:
            D = np.asarray(participation, dtype=float)
        except (TypeError, ValueError):
            raise ModelError(f"participation = {_short(participation)}: must be an N x 3 "
                             f"matrix of real numbers (sqrt(kg) m)") from None
        if D.size == 0:
            D = np.zeros((0, 3))
        if D.ndim != 2 or D.shape[1] != 3:
            raise ModelError(f"participation: has shape {D.shape}, expected (N, 3): one row per "
                             f"mode, one column per body axis; transpose it if you have 3 x N")
        if not np.all(np.isfinite(D)):
            i, j = np.argwhere(~np.isfinite(D))[0]
            raise ModelError(f"participation[{i}, {j}] = {D[i, j]}: must be finite")
        n = D.shape[0]
        w = as_vector("frequencies", frequencies, error=ModelError, length=n,
                      hint="one frequency (rad/s) per row of participation") if n else np.zeros(0)
        bad = np.flatnonzero(w <= 0)
        if bad.size:
            i = int(bad[0])
            raise ModelError(f"frequencies[{i}] = {w[i]}: must be > 0 rad/s; elastic modes have "
                             f"positive frequencies (the rigid modes are implicit)")
        if damping is None:
            z = np.zeros(n)
        else:
            z = np.atleast_1d(as_vector("damping", damping, error=ModelError))
            if z.size == 1:
                z = np.full(n, float(z[0]))
            if z.size != n:
                raise ModelError(f"damping: has {z.size} entries, expected 1 or {n} (one per "
                                 f"mode)")
        bad = np.flatnonzero((z < 0) | (z >= 1))
        if bad.size:
            i = int(bad[0])
            raise ModelError(f"damping[{i}] = {z[i]}: must be in [0, 1) (an underdamped mode); "
                             f"pass a damping ratio, not a percentage")
        S = J - D.T @ D
        ev, V = np.linalg.eigh(0.5 * (S + S.T))
        if not ev[0] > 1e-12 * np.linalg.eigvalsh(J)[-1]:
            ax = np.round(V[:, 0], 6).tolist()
            raise ModelError(
                f"participation: the mass matrix [[J, Delta^T], [Delta, I]] is not positive "
                f"definite: J - Delta^T Delta has eigenvalue {ev[0]:.6g} kg m^2 along axis {ax} "
                f"(must be > 0); the modes carry more inertia than the spacecraft about that "
                f"axis: increase J or reduce the participation (check that the modes are "
                f"mass-normalised)")
        self._J = _freeze(J)
        self._D = _freeze(D)
        self._w = _freeze(w)
        self._z = _freeze(z)

    # --- construction -------------------------------------------------------------------
    @classmethod
    def from_single_axis(cls, plant: FlexibleSpacecraft, axis="z", other_inertias=None, *,
                         name: str | None = None) -> "FlexibleSpacecraft3":
        """Embed a single-axis plant about a principal axis.

        ``J = diag`` with ``plant.J`` on ``axis`` and ``other_inertias`` (the two others, in
        axis order x, y, z) elsewhere; ``Delta`` has ``plant.coupling`` in the ``axis`` column
        and zeros elsewhere; same frequencies and damping. With a direct body torque about
        ``axis`` the three-axis equations are then the paper's Eq. 2.

        Parameters
        ----------
        plant : FlexibleSpacecraft
            Modal data (``M_qq = I``, diagonal ``K_qq``, ``C_qq``).
        axis : {"x", "y", "z"} or {0, 1, 2}
        other_inertias : (float, float)
            The principal inertias about the two other axes, kg m^2, ascending axis order.
        """
        if not isinstance(plant, FlexibleSpacecraft):
            raise ModelError(f"plant = {_short(plant)}: must be a flexslew.FlexibleSpacecraft")
        if not plant.is_modal:
            raise ModelError("plant: must have modal data (M_qq = I, diagonal K_qq and C_qq) "
                             "to embed in three axes; diagonalise it first")
        a = _axis_index(axis)
        if other_inertias is None:
            raise ModelError("other_inertias: required, the principal inertias about the two "
                             "other axes in kg m^2, e.g. other_inertias=(40.0, 35.0)")
        oi = as_vector("other_inertias", other_inertias, error=ModelError, length=2,
                       hint="the two principal inertias about the other axes, kg m^2")
        for k, v in enumerate(oi):
            if not v > 0:
                raise ModelError(f"other_inertias[{k}] = {v}: must be > 0 kg m^2")
        diag = np.insert(oi, a, plant.J)
        D = np.zeros((plant.n_modes, 3))
        D[:, a] = plant.coupling
        return cls(np.diag(diag), D, plant.frequencies, plant.damping,
                   name=name or f"{plant.name}@{'xyz'[a]}")

    @classmethod
    def from_modal_data(cls, J, source, *, name: str = "modal data") -> "FlexibleSpacecraft3":
        """From modal data: a mapping or a TOML/CSV file of ``Delta``, ``omega``, ``zeta``.

        Parameters
        ----------
        J : array_like, shape (3, 3) or None
            The inertia tensor, kg m^2; None to read it from a TOML file's ``J``.
        source : mapping or path
            A mapping with ``participation`` (N x 3), ``frequencies`` (rad/s) and ``damping``;
            a ``.toml`` file with those keys (and optionally ``J``), top level or under
            ``[plant]``; or a ``.csv`` file with a header ``frequency_rad_s, damping, delta_x,
            delta_y, delta_z`` and one row per mode (the table a finite-element modal analysis
            gives, participation factors mass-normalised).
        """
        if isinstance(source, (str, Path)):
            path = Path(source)
            try:
                text = path.read_text(encoding="utf-8")
            except OSError as exc:
                raise ModelError(f"modal data file {str(path)!r}: cannot be read "
                                 f"({exc.strerror or exc}); check the path") from None
            except UnicodeDecodeError:
                raise ModelError(f"modal data file {str(path)!r}: is not UTF-8 text") from None
            suffix = path.suffix.lower()
            if suffix == ".toml":
                data = _read_toml(text, str(path))
            elif suffix == ".csv":
                data = _read_csv(text, str(path))
            else:
                raise ModelError(f"modal data file {str(path)!r}: unknown format "
                                 f"{suffix or '(none)'!r}; use .toml or .csv")
            where = str(path)
        elif isinstance(source, dict):
            data, where = dict(source), "modal data"
        else:
            raise ModelError(f"source = {_short(source)}: must be a mapping or a path to a "
                             f".toml or .csv file")
        known = {"J", "participation", "frequencies", "damping"}
        extra = sorted(set(data) - known)
        if extra:
            raise ModelError(f"{where}: unknown key {extra[0]!r}; the keys are "
                             f"{sorted(known)}")
        if J is None:
            if "J" not in data:
                raise ModelError(f"{where}: J is missing; give J (3 x 3, kg m^2) in the file "
                                 f"or as the argument")
            J = data["J"]
        elif "J" in data:
            raise ModelError(f"{where}: J is given both in the file and as the argument; pass "
                             f"J=None to use the file's")
        for k in ("participation", "frequencies"):
            if k not in data:
                raise ModelError(f"{where}: {k} is missing; modal data needs participation "
                                 f"(N x 3), frequencies (rad/s) and damping")
        return cls(J, data["participation"], data["frequencies"], data.get("damping"),
                   name=name)

    # --- data ---------------------------------------------------------------------------
    @property
    def J(self) -> np.ndarray:
        return self._J

    @property
    def participation(self) -> np.ndarray:
        """``Delta`` (N x 3)."""
        return self._D

    @property
    def frequencies(self) -> np.ndarray:
        return self._w

    @property
    def damping(self) -> np.ndarray:
        return self._z

    @property
    def n_modes(self) -> int:
        return int(self._D.shape[0])

    @property
    def M(self) -> np.ndarray:
        """The mass matrix ``[[J, Delta^T], [Delta, I]]`` of ``[omega; eta']``."""
        n = self.n_modes
        M = np.eye(3 + n)
        M[:3, :3] = self._J
        M[:3, 3:] = self._D.T
        M[3:, :3] = self._D
        return M

    def effective_inertia(self) -> np.ndarray:
        """``J - Delta^T Delta``: the inertia a sudden torque sees (the single-axis 1/b_hat)."""
        return self._J - self._D.T @ self._D

    def along(self, axis, *, wheels=None) -> FlexibleSpacecraft:
        """The single-axis plant for rotations about the unit vector ``axis`` (in B).

        ``J_e = e^T J e`` (``e^T J_w e`` with ``J_w = J - G diag(J_s) G^T`` when ``wheels`` is
        given: the inertia the wheels' torque acts on), coupling ``Delta e``, same modes: the
        model the paper's reference acts on along an eigen-axis.
        """
        e = _unit("axis", axis)
        J = self._J if wheels is None or wheels.n_wheels == 0 else (
            self._J - wheels.spin_axis_inertia)
        return FlexibleSpacecraft(float(e @ J @ e), self._D @ e, self._w, self._z,
                                  name=f"{self.name} along {np.round(e, 4).tolist()}")

    def __repr__(self):
        return (f"FlexibleSpacecraft3(J=diag~{np.round(np.diag(self._J), 4).tolist()}, "
                f"n_modes={self.n_modes})")

    def to_dict(self) -> dict:
        return {"J": self._J.tolist(), "participation": self._D.tolist(),
                "frequencies": self._w.tolist(), "damping": self._z.tolist()}


def _axis_index(axis) -> int:
    if isinstance(axis, str) and axis.lower() in AXES:
        return AXES[axis.lower()]
    if isinstance(axis, (int, np.integer)) and not isinstance(axis, bool) and 0 <= axis <= 2:
        return int(axis)
    raise ModelError(f"axis = {_short(axis)}: must be 'x', 'y', 'z' or 0, 1, 2 (a principal "
                     f"axis)")


def _unit(name: str, v) -> np.ndarray:
    e = as_vector(name, v, error=ModelError, length=3, hint="a 3-vector in the body frame")
    n = float(np.linalg.norm(e))
    if not n > 0:
        raise ModelError(f"{name} = {e.tolist()}: must be non-zero (a direction)")
    return e / n


def _read_toml(text: str, where: str) -> dict:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"modal data file {where!r}: is not valid TOML ({exc})") from None
    if "plant" in data:
        if not isinstance(data["plant"], dict) or len(data) != 1:
            raise ModelError(f"modal data file {where!r}: [plant] must be a table and the only "
                             f"top-level entry")
        data = data["plant"]
    return data


_CSV_COLUMNS = ("frequency_rad_s", "damping", "delta_x", "delta_y", "delta_z")


def _read_csv(text: str, where: str) -> dict:
    rows = [r for r in csv.reader(io.StringIO(text)) if r and not r[0].lstrip().startswith("#")]
    if not rows:
        raise ModelError(f"modal data file {where!r}: is empty; expected a header "
                         f"{', '.join(_CSV_COLUMNS)} and one row per mode")
    header = [h.strip() for h in rows[0]]
    if sorted(header) != sorted(_CSV_COLUMNS):
        raise ModelError(f"modal data file {where!r}: header {header} must hold exactly the "
                         f"columns {list(_CSV_COLUMNS)} (any order)")
    idx = [header.index(c) for c in _CSV_COLUMNS]
    vals = []
    for line, r in enumerate(rows[1:], start=2):
        if len(r) != len(header):
            raise ModelError(f"modal data file {where!r}, row {line}: has {len(r)} fields, "
                             f"expected {len(header)}")
        try:
            vals.append([float(r[i]) for i in idx])
        except ValueError:
            raise ModelError(f"modal data file {where!r}, row {line}: {r} is not all numbers"
                             ) from None
    if not vals:
        raise ModelError(f"modal data file {where!r}: has a header but no modes")
    a = np.array(vals)
    if not np.all(np.isfinite(a)):
        raise ModelError(f"modal data file {where!r}: holds a non-finite number")
    return {"frequencies": a[:, 0], "damping": a[:, 1], "participation": a[:, 2:5]}
