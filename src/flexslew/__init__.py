"""flexslew: attitude-slew control of flexible spacecraft.

Input shaping and variable-structure output feedback (Q. Hu, J. Sound Vib. 318, 2008).

The public names below are imported on first use (PEP 562), so that ``import flexslew`` and
the command line's start (``flexslew --help``, ``flexslew scenarios``) do not pay for SciPy,
Numba and the engine until a command needs them. ``from flexslew import simulate`` and
``flexslew.simulate`` work as before; so does ``flexslew.engine`` (any submodule).
"""

from ._lazy import lazy_names

__version__ = "0.1.0"

#: public name -> the submodule that defines it
_LAZY = {
    "Actuator": "actuator", "Sensors": "actuator",
    "Appendage": "appendage", "from_appendages": "appendage", "paper_appendage": "appendage",
    "VSOFC": "controllers", "PIDAntiWindup": "controllers",
    "Disturbance": "disturbance",
    "BatchResult": "engine", "Sample": "engine", "simulate": "engine",
    "simulate_batch": "engine",
    "CampaignError": "errors", "ControllerError": "errors", "DivergenceError": "errors",
    "FlexslewError": "errors", "ModelError": "errors", "OutputError": "errors",
    "ScenarioError": "errors", "ShaperError": "errors", "SimulationError": "errors",
    "METRIC_KEYS": "metrics",
    "FlexibleSpacecraft": "model",
    "ReferenceModel": "reference",
    "SimResult": "result",
    **{n: "shaping" for n in ("SHAPERS", "Shaper", "design_robust", "design_robust_modes",
                              "ei", "ei2", "ei3", "insensitivity", "mzv", "paper_shaper",
                              "parse", "sensitivity", "zv", "zvd", "zvdd", "zvdn")},
    "Uncertainty": "uncertainty",
}

__all__ = [
    "FlexibleSpacecraft", "Appendage", "from_appendages", "paper_appendage",
    "ReferenceModel", "PIDAntiWindup", "VSOFC", "Actuator", "Sensors",
    "Disturbance", "Uncertainty", "simulate", "simulate_batch", "Sample", "BatchResult",
    "SimResult", "METRIC_KEYS",
    "Shaper", "SHAPERS", "zv", "zvd", "zvdd", "zvdn", "mzv", "ei", "ei2", "ei3", "parse",
    "paper_shaper", "sensitivity", "insensitivity", "design_robust", "design_robust_modes",
    "FlexslewError", "ModelError", "ShaperError", "ControllerError", "SimulationError",
    "DivergenceError", "ScenarioError", "CampaignError", "OutputError",
    "__version__",
]


__getattr__, __dir__ = lazy_names(__name__, globals(), _LAZY, __all__)
