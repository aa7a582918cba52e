"""flexslew: attitude-slew control of flexible spacecraft.

Input shaping and variable-structure output feedback (Q. Hu, J. Sound Vib. 318, 2008).
"""

from .actuator import Actuator, Sensors
from .appendage import Appendage, from_appendages, paper_appendage
from .controllers import VSOFC, PIDAntiWindup
from .disturbance import Disturbance
from .engine import BatchResult, Sample, simulate, simulate_batch
from .errors import (CampaignError, ControllerError, DivergenceError, FlexslewError, ModelError,
                     OutputError, ScenarioError, ShaperError, SimulationError)
from .metrics import METRIC_KEYS
from .model import FlexibleSpacecraft
from .reference import ReferenceModel
from .result import SimResult
from .shaping import (SHAPERS, Shaper, design_robust, design_robust_modes, ei, ei2, ei3,
                      insensitivity, mzv, paper_shaper, parse, sensitivity, zv, zvd, zvdd,
                      zvdn)
from .uncertainty import Uncertainty

__version__ = "0.1.0"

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
