"""Feedback controllers: the PID + anti-windup baseline and the VSOFC (paper Secs. 3.2-3.3, 4.1),
and any linear controller from python-control (``LTIController``).

Controllers are parameter objects (frozen dataclasses) following the protocol of
:class:`~flexslew.controllers.base.Controller`, registered by kind in :data:`REGISTRY`; the
compiled engine reads them through ``code`` and ``as_array()``.
"""

from .base import (REGISTRY, Controller, PythonController, Signals, get, kinds,
                   register)
from .lti import LTIController, lead_lag, lqr_rigid, pd_notch
from .numba_law import NumbaController
from .pid import PIDAntiWindup
from .sliding_modes import SuperTwisting, levant_gains
from .vsofc import VSOFC

__all__ = ["Controller", "PythonController", "Signals", "REGISTRY", "register", "get", "kinds",
           "PIDAntiWindup", "VSOFC", "SuperTwisting", "levant_gains", "LTIController", "pd_notch",
           "lead_lag", "lqr_rigid", "NumbaController"]
