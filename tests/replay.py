"""Replay a controller's own protocol step (``output``, then ``update`` with the applied
torque) over the signals a compiled run recorded (tests/test_controllers.py and others).

Open loop: a rounding difference cannot grow through the plant, so the commands and channels
can be compared sample by sample with the run's."""

from __future__ import annotations

import numpy as np

from flexslew.controllers import Signals


def replay(c, r, b_hat: float, dt: float):
    """``(u_c, channels)``: the command and the channel tuple of each sample of ``r``."""
    x = c.initial_state()
    uc = np.empty(r.t.size)
    channels = []
    for k in range(r.t.size):
        sig = Signals(np.array([r.theta[k], r.theta_rate[k]]), r.command[k], r.theta_ref[k],
                      r.theta_ref_rate[k], r.torque_ref[k])
        uc[k], ch = c.output(x, sig, b_hat, dt)
        channels.append(ch)
        x = c.update(x, sig, b_hat, uc[k], r.torque[k], dt)
    return uc, channels
