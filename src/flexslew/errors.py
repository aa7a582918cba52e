"""The error hierarchy of flexslew (see docs/develop.md, "Errors").

Every error a user can provoke with bad input is a subclass of :class:`FlexslewError`,
itself a :class:`ValueError`. Messages name the argument, the value, the constraint and
the fix, e.g. ``"frequencies[2] = -3.0: must be > 0 rad/s; pass the natural frequency
in rad/s"``.
"""

from __future__ import annotations

__all__ = [
    "FlexslewError",
    "ModelError",
    "ShaperError",
    "ControllerError",
    "SimulationError",
    "DivergenceError",
    "ScenarioError",
    "CampaignError",
    "OutputError",
]


class FlexslewError(ValueError):
    """Base class of every flexslew input error."""


class ModelError(FlexslewError):
    """Invalid plant data: frequencies, damping, inertia, couplings, matrices."""


class ShaperError(FlexslewError):
    """A shaper that cannot be designed or realised (damping range, sample period)."""


class ControllerError(FlexslewError):
    """Controller parameters that violate the paper's conditions (lambda > 0, ...)."""


class SimulationError(FlexslewError):
    """Invalid simulation settings (dt, duration) or a run that cannot proceed."""


class DivergenceError(SimulationError):
    """The simulated state became non-finite; the message gives the time and the state."""


class ScenarioError(FlexslewError):
    """A scenario file that does not validate: the message names the file and key path."""


class CampaignError(FlexslewError):
    """A campaign definition that cannot run: unknown parameter, bad bounds, invalid draws."""


class OutputError(FlexslewError):
    """An output directory or file that cannot be written safely: read-only, full, a symlink, a
    file where a directory is needed, or in use by another job."""


class ShortRunWarning(UserWarning):
    """A run that ends before its shaped command is fully issued: only part of the slew is
    commanded, so its metrics describe a different manoeuvre (issue 9)."""
