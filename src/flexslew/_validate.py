"""Small validators shared by the modules: they raise the given error with a message that
names the field, the value, the constraint and the fix."""

from __future__ import annotations

import re

import numpy as np

from .errors import FlexslewError


def as_float(name: str, value, *, error=FlexslewError, positive=False, nonnegative=False,
             hint: str = "", text: bool = False) -> float:
    """Return ``value`` as a finite float, or raise ``error`` naming ``name``.

    Text is refused (``VSOFC(lam="0.6")`` is a caller's mistake, not a number) unless ``text``
    is True, for the parsers of text formats (``parse("zv:3.161")``).
    """
    if isinstance(value, (bool, np.bool_)):
        raise error(f"{name} = {value!r}: must be a real number, not a boolean{_hint(hint)}")
    if isinstance(value, str) and not text:
        raise error(f"{name} = {_short(value)}: must be a real number, not text (a string); "
                    f"pass a number{_hint(hint)}")
    if isinstance(value, (bytes, bytearray, complex, np.complexfloating)) or (
            isinstance(value, np.ndarray) and value.ndim):
        raise error(f"{name} = {_short(value)}: must be a real number{_hint(hint)}")
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise error(f"{name} = {_short(value)}: must be a real number{_hint(hint)}") from None
    if not np.isfinite(x):
        raise error(f"{name} = {x}: must be finite{_hint(hint)}")
    if positive and not x > 0:
        raise error(f"{name} = {x}: must be > 0{_hint(hint)}")
    if nonnegative and not x >= 0:
        raise error(f"{name} = {x}: must be >= 0{_hint(hint)}")
    return x


def as_bool(name: str, value, *, error=FlexslewError, hint: str = "") -> bool:
    """Return ``value`` if it is a boolean (``True``/``False``, NumPy's too), else raise.

    Strings such as ``"false"`` and numbers such as ``0`` are refused, never read as truthy.
    """
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise error(f"{name} = {_short(value)}: must be true or false (a boolean){_hint(hint)}")


def as_int(name: str, value, *, error=FlexslewError, lo: int | None = None,
           hi: int | None = None, hint: str = "") -> int:
    """Return ``value`` as an int in ``[lo, hi]`` (booleans and non-integral floats refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        if isinstance(value, (float, np.floating)) and np.isfinite(value) and value == int(value):
            value = int(value)
        else:
            raise error(f"{name} = {_short(value)}: must be an integer{_hint(hint)}")
    v = int(value)
    if lo is not None and v < lo:
        raise error(f"{name} = {_short(v)}: must be >= {lo}{_hint(hint)}")
    if hi is not None and v > hi:
        raise error(f"{name} = {_short(v)}: must be <= {hi}{_hint(hint)}")
    return v


def as_vector(name: str, value, *, error=FlexslewError, length: int | None = None,
              hint: str = "") -> np.ndarray:
    """Return ``value`` as a finite 1-D float array, or raise ``error`` naming ``name``.

    A scalar is a vector of one entry. Strings, bytes, booleans (``True`` is not ``1.0``) and
    complex numbers are refused.
    """
    if _not_numbers(value):
        raise error(f"{name} = {_short(value)}: must be a sequence of real numbers (not "
                    f"booleans, strings or None){_hint(hint)}")
    try:
        with np.errstate(over="ignore"):
            arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError, OverflowError):
        raise error(f"{name} = {_short(value)}: must be a sequence of real numbers"
                    f"{_hint(hint)}") from None
    if arr.ndim != 1:
        raise error(f"{name}: must be one-dimensional, got shape {arr.shape}{_hint(hint)}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        i = int(bad[0])
        raise error(f"{name}[{i}] = {arr[i]}: must be finite{_hint(hint)}")
    if length is not None and arr.size != length:
        raise error(f"{name}: has {arr.size} entries, expected {length}{_hint(hint)}")
    return arr


def as_matrix(name: str, value, n: int, *, error=FlexslewError, symmetric=False,
              hint: str = "") -> np.ndarray:
    """Return ``value`` as a finite ``(n, n)`` float array (optionally symmetric)."""
    if _not_numbers(value):
        raise error(f"{name}: must be a matrix of real numbers (not booleans, strings or None)"
                    f"{_hint(hint)}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise error(f"{name}: must be a matrix of real numbers{_hint(hint)}") from None
    if arr.shape != (n, n):
        raise error(f"{name}: has shape {arr.shape}, expected ({n}, {n}){_hint(hint)}")
    if not np.all(np.isfinite(arr)):
        i, j = np.argwhere(~np.isfinite(arr))[0]
        raise error(f"{name}[{i}, {j}] = {arr[i, j]}: must be finite{_hint(hint)}")
    if symmetric:
        scale = max(1.0, float(np.max(np.abs(arr), initial=0.0)))
        asym = float(np.max(np.abs(arr - arr.T), initial=0.0))
        if asym > 1e-10 * scale:
            raise error(f"{name}: must be symmetric, max |{name} - {name}^T| = {asym:.3g}"
                        f"{_hint(hint)}")
        arr = 0.5 * (arr + arr.T)
    return arr


def _not_numbers(value, depth: int = 0) -> bool:
    """True when ``value`` holds a boolean, string, bytes, complex or None (at any nesting)."""
    if value is None or isinstance(value, (bool, np.bool_, str, bytes, bytearray, complex,
                                           np.complexfloating, dict, set)):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype.kind not in "iuf"
    if isinstance(value, (list, tuple)) and depth < 3:
        return any(_not_numbers(v, depth + 1) for v in value)
    return False


def check_finite(name: str, value, *, error=FlexslewError, cause: str = "",
                 hint: str = ""):
    """Raise ``error`` when a *computed* value (scalar or array) is not finite.

    For values that are finite inputs but overflow (or turn NaN) after arithmetic: ``name``
    says what was computed, ``cause`` which input made it so.
    """
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise error(f"{name} is not finite{(' (' + cause + ')') if cause else ''}: the input "
                    f"leaves the floating-point range{_hint(hint)}")
    return value


def _short(value, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters (a 5000-digit seed stays readable)."""
    try:
        r = repr(value)
    except Exception:  # a repr that fails (a 5000-digit int) must not hide the real error
        if isinstance(value, int):
            return f"<an integer of {len(format(value, 'x')) * 1.204:.0f} digits>"
        r = f"<{type(value).__name__}>"
    return r if len(r) <= limit else r[:limit - 3] + "..."


def _hint(hint: str) -> str:
    return f"; {hint}" if hint else ""


#: what a scenario's text may not hold: the C0 controls but tab and newline (a carriage return
#: rewrites the line it is printed on, ESC starts a terminal escape sequence), DEL and C1
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def control_characters(data, path: str = "") -> list:
    """``[(path, message)]`` for every string of ``data`` (a parsed TOML document: values and
    keys, at any depth) that holds a control character other than tab and newline. Text read
    from a file someone else wrote is printed to the terminal (names, descriptions, labels),
    where such characters can change the window title, colour or hide output and rewrite
    lines; refused when the file is read. Paths name a key whole only when it is printable."""
    out = []
    items = data.items() if isinstance(data, dict) else enumerate(data)
    for k, v in items:
        if isinstance(k, str) and _CONTROL.search(k):
            name = repr(k)
            m = _CONTROL.search(k)
            out.append((f"{path}.{name}" if path else name,
                        f": the key holds the control character U+{ord(m.group()):04X}; "
                        f"remove it (a scenario's text is printed to the terminal)"))
            continue
        p = f"{path}[{k}]" if isinstance(k, int) else (f"{path}.{k}" if path else str(k))
        if isinstance(v, str):
            m = _CONTROL.search(v)
            if m:
                out.append((p, f"= {_short(v)}: holds the control character "
                               f"U+{ord(m.group()):04X} at position {m.start()}; remove it (a "
                               f"scenario's text is printed to the terminal, where control "
                               f"characters can rewrite what it shows)"))
        elif isinstance(v, (dict, list, tuple)):
            out += control_characters(v, p)
    return out

