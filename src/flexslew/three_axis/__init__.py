"""Three-axis slews of a flexible spacecraft with a reaction-wheel cluster (docs/three_axis.md).

The public names below are imported on first use (PEP 562, as in ``flexslew``): a command that
only asks whether a file is a three-axis scenario (``three_axis.scenario.is_three_axis``, the
campaign command's first step) does not load the three-axis engine, controllers and builders.
``from flexslew.three_axis import simulate3`` and ``flexslew.three_axis.simulate`` (any
submodule) work as before.
"""

from .._lazy import lazy_names

#: public name -> the submodule that defines it
_LAZY = {
    "Beam": "beams", "beam_pair": "beams", "from_beams": "beams",
    "PID3": "controllers", "VSOFC3": "controllers",
    "HingedPanel": "panels", "from_hinged_panels": "panels",
    "FlexibleSpacecraft3": "plant",
    "METRIC_KEYS3": "simulate", "Result3": "simulate", "simulate3": "simulate",
    "simulate3_batch": "simulate",
    "EigenAxisSlew": "slew",
    "BodyTorque": "wheels", "WheelCluster": "wheels",
}

__all__ = ["FlexibleSpacecraft3", "WheelCluster", "BodyTorque", "PID3", "VSOFC3",
           "EigenAxisSlew", "simulate3", "simulate3_batch", "Result3", "METRIC_KEYS3",
           "HingedPanel", "from_hinged_panels", "Beam", "beam_pair", "from_beams"]


__getattr__, __dir__ = lazy_names(__name__, globals(), _LAZY, __all__)
