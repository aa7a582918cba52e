"""Tests of controllers written in Python (``controllers.PythonController``, protocol rule 10):
the compiled loop calls their ``output``/``update`` back at every sample.

Truths: the same law compiled (a static-gain ``LTIController``, the built-in ``VSOFC``) gives the
same run; a single run equals its batch row; bad returns give a ``ControllerError`` naming the
method and the time.
"""

import math
from dataclasses import dataclass

import numpy as np
import pytest

from flexslew import (Actuator, ControllerError, FlexibleSpacecraft, ReferenceModel, Sample,
                      Sensors, Uncertainty, VSOFC, simulate, simulate_batch)
from flexslew.controllers import REGISTRY, PythonController, register

PLANT = FlexibleSpacecraft.paper()
REF = ReferenceModel(bandwidth=0.3, damping=1.0)


@pytest.fixture
def registered():
    """Register test classes for one test only, leaving REGISTRY as it was."""
    before = dict(REGISTRY)
    yield register
    REGISTRY.clear()
    REGISTRY.update(before)


def _pd(register_):
    @register_
    @dataclass(frozen=True)
    class MyPD(PythonController):
        kp: float = 0.675
        kd: float = 8.1
        kind = "my_pd"

        def output(self, x, sig, b_hat, dt):
            e, ed = sig.theta_m - sig.y[0], sig.theta_m_rate - sig.y[1]
            return self.kp * e + self.kd * ed + sig.T_m, ()

        def update(self, x, sig, b_hat, u_c, T, dt):
            return x
    return MyPD


def test_python_pd_equals_the_compiled_static_gain(registered):
    # Truth: LTIController(ss(D = [[kp, kd]])) computes ((0 + kp e) + kd e') + 1.0 T_m, the
    # same floating-point operations as the Python law: the runs agree bit for bit.
    control = pytest.importorskip("control")
    from flexslew.controllers import LTIController
    MyPD = _pd(registered)
    kw = dict(reference=REF, duration=4.0, dt=1e-3, uncertainty=Uncertainty.paper(), seed=3,
              sensors=Sensors(theta_noise=1e-4, rate_noise=1e-4))
    r = simulate(PLANT, MyPD(), **kw)
    lti = simulate(PLANT, LTIController(control.ss([], [], [], [[0.675, 8.1]])), **kw)
    for name in ("theta", "theta_rate", "torque_command", "torque", "energy"):
        assert np.array_equal(getattr(r, name), getattr(lti, name)), name
    assert np.any(r.torque != r.torque_command)               # the wheel saturates


def _vsofc_in_python(register_):
    @register_
    @dataclass(frozen=True)
    class PyVSOFC(PythonController):
        inner: VSOFC = VSOFC(compensator=True, switching="tanh")
        kind = "py_vsofc"
        n_states = 2
        channels = ("S", "gamma", "w")

        def initial_state(self):
            return self.inner.initial_state()

        def output(self, x, sig, b_hat, dt):
            return self.inner.output(x, sig, b_hat, dt)

        def update(self, x, sig, b_hat, u_c, T, dt):
            return self.inner.update(x, sig, b_hat, u_c, T, dt)
    return PyVSOFC


def test_python_vsofc_equals_the_builtin_with_its_channels(registered):
    # Truth: the built-in VSOFC's compiled law; its protocol step run as a Python controller
    # through the callback. The recorded channels S and gamma fill SimResult.S and .gamma.
    PyVSOFC = _vsofc_in_python(registered)
    kw = dict(reference=REF, duration=6.0, dt=1e-3, uncertainty=Uncertainty.paper(), seed=5,
              actuator=Actuator(rate_limit=1.0))
    r = simulate(PLANT, PyVSOFC(), **kw)
    b = simulate(PLANT, VSOFC(compensator=True, switching="tanh"), **kw)
    assert np.max(np.abs(b.gamma)) > 1e-3                    # the compensator acts
    # bit for bit: the Python step runs the compiled law's own tanh (_kernels._tanh.py_func)
    for name in ("theta", "torque", "S", "gamma"):
        np.testing.assert_array_equal(getattr(r, name), getattr(b, name), err_msg=name)
    # three channels from the callback, by name, as the compiled law records them
    assert list(r.channels) == list(b.channels) == ["S", "gamma", "w"]
    for name in b.channels:
        np.testing.assert_array_equal(r.channels[name], b.channels[name], err_msg=name)


def test_batch_rows_equal_single_runs(registered):
    MyPD = _pd(registered)
    samples = [Sample(seed=1), Sample(seed=2, uncertainty=Uncertainty.paper()),
               Sample(seed=3, actuator=Actuator(torque_limit=0.3),
                      sensors=Sensors(theta_noise=1e-4))]
    kw = dict(reference=REF, duration=3.0, dt=1e-3, residual_after=1.0)
    batch = simulate_batch(PLANT, MyPD(), samples, **kw)
    assert batch.errors == [None] * 3
    for i, s in enumerate(samples):
        m = simulate(PLANT, MyPD(), uncertainty=s.uncertainty, actuator=s.actuator,
                     sensors=s.sensors, seed=s.seed, **kw).metrics()
        for key, v in m.items():
            assert batch.row(i)[key] == v or (math.isnan(v) and math.isnan(batch.row(i)[key]))


def _bad(register_, out=None, upd=None, raise_at=None, n_states=0, channels=(), kind="bad"):
    @dataclass(frozen=True)
    class Bad(PythonController):

        def output(self, x, sig, b_hat, dt):
            if raise_at is not None and sig.theta_m > raise_at:
                raise RuntimeError("boom")
            return out(sig) if out else (0.1, ())

        def update(self, x, sig, b_hat, u_c, T, dt):
            return upd(x) if upd else x
    Bad.kind, Bad.n_states, Bad.channels = kind, n_states, channels
    return register_(Bad)


@pytest.mark.parametrize("kw, match", [
    (dict(out=lambda sig: (math.nan, ())), r"Bad\.output at t = 0 s \(sample 0\) returned "
                                           r"\(nan, \(\)\): must be \(u_c, recorded\)"),
    (dict(out=lambda sig: 0.1), r"Bad\.output at t = 0 s .*returned 0\.1: must be \(u_c, "),
    (dict(out=lambda sig: ("x", ())), r"returned \('x', \(\)\): must be"),
    (dict(out=lambda sig: (0.1, (1.0,))), r"a tuple of 0 finite values"),
    (dict(out=lambda sig: (True, ())), r"returned \(True, \(\)\)"),
    (dict(raise_at=0.01), r"Bad\.output at t = [0-9.]+ s \(sample \d+\) returned "
                          r"RuntimeError\('boom'\): raised RuntimeError: boom"),
    (dict(n_states=1, upd=lambda x: np.zeros(2)), r"Bad\.update at t = 0 s .*must be the next "
                                                  r"state, 1 finite numbers"),
    (dict(n_states=1, upd=lambda x: x + np.inf), r"Bad\.update .*1 finite numbers"),
])
def test_bad_python_controller_gives_controller_error(registered, kw, match):
    Bad = _bad(registered, **kw)
    with pytest.raises(ControllerError, match=match):
        simulate(PLANT, Bad(), reference=REF, duration=2.0, dt=1e-3)


def test_bad_sample_of_a_batch_reported_others_run(registered):
    Bad = _bad(registered, out=lambda sig: (math.nan if sig.y[0] > 1e9 else 0.05, ()))
    ok = simulate_batch(PLANT, Bad(), [Sample(), Sample(seed=1)], duration=1.0, dt=1e-3)
    assert ok.errors == [None, None]
    Bad2 = _bad(registered, out=lambda sig: (math.nan, ()), kind="bad2")
    b = simulate_batch(PLANT, Bad2(), [Sample(), Sample(seed=1)], duration=1.0, dt=1e-3)
    assert all("Bad.output at t = 0 s" in e for e in b.errors)
    assert np.all(np.isnan(b.metrics["peak_torque_Nm"]))


def test_channels_by_name_any_number_distinct(registered):
    # Truth: the callback records each named channel at its own sample (here the sample time
    # and its multiples, known exactly); repeated or empty names are refused at registration.
    @dataclass(frozen=True)
    class Four(PythonController):
        kind = "four"
        n_states = 1
        channels = ("k", "twice", "thrice", "S")

        def output(self, x, sig, b_hat, dt):
            return 0.0, (x[0], 2.0 * x[0], 3.0 * x[0], -x[0])

        def update(self, x, sig, b_hat, u_c, T, dt):
            return x + 1.0
    registered(Four)
    r = simulate(PLANT, Four(), duration=0.05, dt=1e-3)
    k = np.arange(51.0)
    assert list(r.channels) == ["k", "twice", "thrice", "S"]
    for name, m in (("k", 1.0), ("twice", 2.0), ("thrice", 3.0), ("S", -1.0)):
        assert np.array_equal(r.channels[name], m * k), name
    assert np.array_equal(r.S, -k) and np.all(r.gamma == 0.0)     # S by name; no gamma
    with pytest.raises(TypeError):
        r.channels["k"] = k                                     # a read-only mapping
    b = simulate_batch(PLANT, Four(), [Sample(), Sample(seed=1)], duration=0.05, dt=1e-3)
    assert b.errors == [None, None]
    for bad in (("a", "a"), ("a", ""), ("a", 1)):
        @dataclass(frozen=True)
        class Dup(PythonController):
            kind = "dup"
            channels = bad
        with pytest.raises(ControllerError, match=r"Dup\.channels = .*distinct names"):
            registered(Dup)
