"""The controller protocol, the registry ``{kind: class}``, and the shared parameter checks.

A new controller is one module: a frozen dataclass subclassing :class:`Controller` that follows
the rules below, decorated with :func:`register`, with its compiled law in ``_kernels.py``
(``_control`` and ``_update``, one dispatch line each; see docs/develop.md, "Adding a
controller").
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from typing import ClassVar, NamedTuple

import numpy as np

from .._validate import _short, as_bool, as_float
from ..errors import ControllerError

__all__ = ["Controller", "PythonController", "Signals", "REGISTRY", "register", "get", "kinds",
           "KERNEL_CODES"]

#: The laws the compiled kernel has (``_kernels.PID``, ``VSOFC``, ``LTI``, ``PYTHON``, ``STA``;
#: a test
#: checks that they match): a registered controller must name one of them as its ``code``.
KERNEL_CODES = {0: "pid", 1: "vsofc", 2: "lti", 3: "python", 4: "super_twisting",
                5: "numba"}


class Signals(NamedTuple):
    """What a controller is given at sample ``k`` (all SI: rad, rad/s, N m).

    ``y`` the measured outputs, shape ``(p,)``: today ``p = 2``, ``[theta, theta']`` of the
    hub with the sensor noise added; ``r_s`` the shaped command; ``theta_m``, ``theta_m_rate``,
    ``T_m`` the reference model's angle, rate and torque.
    """

    y: np.ndarray
    r_s: float
    theta_m: float
    theta_m_rate: float
    T_m: float


class Controller:
    """Base class of the feedback controllers: the protocol every controller follows.

    A controller is an immutable parameter object (a frozen dataclass). The engine runs it
    once per sample ``t_k = k dt``, holds its command over the sample (zero-order hold), and
    never looks inside it except through what these rules name.

    1. **Kind.** A class attribute ``kind`` (str, a Python identifier): its key in
       :data:`REGISTRY`, the ``type`` of a scenario file's ``[controller]`` section. A
       property ``name``: a short label for legends and reports.
    2. **Parameters.** The dataclass fields, each with a default, checked when the object is
       built (``__post_init__``): a bad value raises ``ControllerError`` naming the field, the
       value, the constraint and the fix (use :func:`param`, :func:`flag`, :func:`choice`).
       :meth:`parameters` returns them as a dict; ``type(c)(**c.parameters()) == c``.
    3. **State.** ``n_states`` (int) and :meth:`initial_state`, an array of that size, the
       state at ``t = 0`` (the engine starts the plant at rest).
    4. **Inputs at each sample.** :class:`Signals`: the measured outputs ``y`` (p,), the shaped
       command ``r_s`` and the reference ``theta_m``, ``theta_m'``, ``T_m``. ``b_hat``, the
       nominal input gain of the plant the controller is designed on, is passed beside them.
    5. **Output.** :meth:`output` ``(x, signals, b_hat, dt) -> (u_c, recorded)``: the commanded
       torque ``u_c`` (float; m = 1 input today) and a tuple of the values of the channels
       named in ``channels``. It must not change ``x``.
    6. **Update, with the applied torque.** After the actuator (saturation, rate limit, lag),
       :meth:`update` ``(x, signals, b_hat, u_c, T, dt) -> x_next`` gets the applied torque
       ``T``: anti-windup and the saturation compensator use ``T - u_c``.
    7. **Recorded channels.** ``channels`` (tuple of distinct str): the names of the values
       :meth:`output` returns for recording, in that order. The kernel records each one
       (``_kernels._record``) and ``SimResult.channels[name]`` holds its series (VSOFC
       ``S``, ``gamma``, ``w``; PID ``integral``; super-twisting ``S``, ``gamma``, ``v``).
       ``SimResult.S`` and ``.gamma`` are the channels of those names (NaN and 0 when there is
       none). A Python controller may name any number; a Numba law at most two.
    8. **Compiled form.** ``code`` (int, a key of :data:`KERNEL_CODES`) selects the law in
       ``_kernels._control`` / ``_kernels._update``, and :meth:`as_array` ``(b_hat, dt)``
       gives the flat float parameters it reads (at least 16; ``dt`` the run's sample period,
       for controllers designed in continuous time). The compiled law must compute what
       :meth:`output` and :meth:`update` compute (tests/test_controllers.py checks each
       registered controller, alone, against the kernel's run).
    9. **Registration.** :func:`register` adds the class to :data:`REGISTRY`; ``simulate``,
       ``simulate_batch`` (and the scenario loader, through :func:`get`) accept registered
       controllers only.
    10. **Python controllers.** A subclass of :class:`PythonController` needs no compiled law:
        the compiled loop calls its :meth:`output` and :meth:`update` back at every sample
        (the GIL is taken for the call). It must return a finite ``u_c``, ``len(channels)``
        finite recorded values and a finite state of ``n_states`` entries; anything
        else (or an exception) stops the run with a ``ControllerError`` naming the method and
        the time.
    """

    kind: ClassVar[str] = ""
    code: ClassVar[int] = -1
    n_states: ClassVar[int] = 0
    channels: ClassVar[tuple] = ()

    @property
    def name(self) -> str:
        return self.kind

    def parameters(self) -> dict:
        """The parameters (dataclass fields) by name."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def initial_state(self) -> np.ndarray:
        return np.zeros(self.n_states)

    # The protocol's required methods, output and update (rules 5, 6), and, for a compiled
    # law, as_array (rule 8), are the subclass's own: there is no base body to inherit, and
    # register() refuses a class that does not define them.


class PythonController(Controller):
    """Base of the controllers written in Python (rule 10): subclass it as a frozen dataclass,
    set ``kind``, ``n_states``, ``channels``, write :meth:`output` and :meth:`update`, and
    decorate with :func:`register`.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> from flexslew.controllers import PythonController, register
    >>> @register
    ... @dataclass(frozen=True)
    ... class MyPD(PythonController):
    ...     kp: float = 0.675
    ...     kd: float = 8.1
    ...     kind = "my_pd"
    ...     def output(self, x, sig, b_hat, dt):
    ...         e, ed = sig.theta_m - sig.y[0], sig.theta_m_rate - sig.y[1]
    ...         return self.kp * e + self.kd * ed + sig.T_m, ()
    ...     def update(self, x, sig, b_hat, u_c, T, dt):
    ...         return x
    """

    code: ClassVar[int] = 3

    def as_array(self, b_hat: float, dt: float | None = None) -> np.ndarray:
        return np.zeros(16)          # slot 0: the run's callback slot, set by the engine


#: Registered controllers by kind.
REGISTRY: dict[str, type] = {}


def register(cls):
    """Class decorator: add a :class:`Controller` subclass to :data:`REGISTRY` under its kind."""
    if not (isinstance(cls, type) and issubclass(cls, Controller)
            and dataclasses.is_dataclass(cls)):
        raise ControllerError(f"register({_short(cls)}): must be a dataclass subclassing "
                              f"flexslew.controllers.Controller")
    kind = cls.__dict__.get("kind")
    if not (isinstance(kind, str) and kind.isidentifier()):
        raise ControllerError(f"{cls.__name__}.kind = {_short(kind)}: must be a name (a Python "
                              f"identifier), the controller's key in the registry")
    if kind in REGISTRY and REGISTRY[kind] is not cls:
        raise ControllerError(f"{cls.__name__}.kind = {kind!r}: already registered by "
                              f"{REGISTRY[kind].__name__}; choose another kind")
    ch = cls.channels             # (NumbaController: the field's default; checked when built)
    if not (isinstance(ch, tuple) and all(isinstance(c, str) and c for c in ch)
            and len(set(ch)) == len(ch)):
        raise ControllerError(f"{cls.__name__}.channels = {_short(cls.channels)}: must be a "
                              f"tuple of distinct names (the recorded channels, "
                              f"SimResult.channels)")
    if cls.code not in KERNEL_CODES:
        raise ControllerError(f"{cls.__name__}.code = {_short(cls.code)}: must name a law of "
                              f"the compiled kernel, one of {sorted(KERNEL_CODES)}")
    # the protocol's required methods: refused here, at registration, not at first use
    need = ("output", "update") + (() if KERNEL_CODES[cls.code] == "python" else ("as_array",))
    missing = [m for m in need if not callable(getattr(cls, m, None))]
    if missing:
        raise ControllerError(f"{cls.__name__}: must define {', '.join(missing)} (the "
                              f"controller protocol, docs/controllers.md; as_array only for a "
                              f"compiled law, code != PYTHON)")
    REGISTRY[kind] = cls
    return cls


def kinds() -> list[str]:
    """The registered kinds, sorted."""
    return sorted(REGISTRY)


def get(kind) -> type:
    """The controller class registered as ``kind``, or a ``ControllerError`` naming the nearest."""
    if isinstance(kind, str) and kind in REGISTRY:
        return REGISTRY[kind]
    near = []
    if isinstance(kind, str):      # nearest by spelling, case ignored ("PID" -> "pid")
        lower = {k.lower(): k for k in REGISTRY}
        near = [lower[m] for m in difflib.get_close_matches(kind.lower(), lower, n=1,
                                                            cutoff=0.0)]
    hint = f"; did you mean {near[0]!r}?" if near else ""
    raise ControllerError(f"controller type = {_short(kind)}: not a registered controller "
                          f"(registered: {', '.join(kinds())}){hint}")


def hold(a: float, dt: float):
    """``(exp(-a dt), (1 - exp(-a dt)) / a)`` of ``x' = -a x + v`` with ``v`` held over ``dt``,
    exact as ``a -> 0`` (``dt (-expm1(-h) / h)``, ``h = a dt``)."""
    h = a * dt
    return math.exp(-h), dt * (1.0 if h == 0.0 else -math.expm1(-h) / h)

#: Largest magnitude a controller parameter may have. The compiled law multiplies at most three
#: parameters together (e.g. ``(1 / b_hat) * Pi * |S| / (1 - delta_B)`` on a state), so with every
#: parameter within 1e100 no product of parameters leaves the float range (1.8e308); any overflow
#: left comes from the state and is reported as a divergence, with its time.
MAX_PARAM = 1e100

#: Largest amplification ``1 / (1 - delta_B)`` of the switching gain (Eq. 39). ``delta_B`` typed
#: in decimal carries a rounding error of about 1.1e-16; within 1e-6 of 1 that error stays below
#: 1.1e-10 of ``1 - delta_B``, one ulp below 1 it is the whole of it (the gain would be a rounding
#: artefact of 4.5e15).
MAX_AMPLIFICATION = 1e6


def param(name: str, value, *, positive=False, nonnegative=False, hint: str = "") -> float:
    """A controller parameter: a finite real (not a boolean), ``|x| <= MAX_PARAM``."""
    x = as_float(name, value, error=ControllerError, positive=positive, nonnegative=nonnegative,
                 hint=hint)
    if abs(x) > MAX_PARAM:
        raise ControllerError(f"{name} = {x!r}: must be within +-{MAX_PARAM:g} (a larger "
                              f"gain overflows float arithmetic inside the law){_h(hint)}")
    return x


def flag(name: str, value) -> bool:
    """A controller switch: only ``True`` or ``False`` (``"false"`` and ``0`` are refused)."""
    return as_bool(name, value, error=ControllerError,
                   hint=f"pass {name}=True or {name}=False")


def choice(name: str, value, options: tuple) -> str:
    """A string option among ``options``."""
    if not isinstance(value, str) or value not in options:
        opts = " or ".join(repr(o) for o in options)
        raise ControllerError(f"{name} = {_short(value)}: must be {opts}")
    return str(value)


def _h(hint: str) -> str:
    return f"; {hint}" if hint else ""
