"""What every controller shares: strict parameter checks (and, below, the protocol and registry)."""

from __future__ import annotations

from .._validate import _short, as_bool, as_float
from ..errors import ControllerError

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
