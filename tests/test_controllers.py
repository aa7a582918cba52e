"""Tests of ``flexslew.controllers``: the paper's parameter conditions and the switching gain."""

import pytest

from flexslew import ControllerError, FlexslewError, PIDAntiWindup, VSOFC


@pytest.mark.parametrize("kw, match", [
    (dict(lam=0.0), r"lam = 0\.0: must be > 0"),              # Eq. 25: stable sliding pole
    (dict(lam=-0.6), r"lam = -0\.6: must be > 0"),
    (dict(lam0=0.0), r"lam0 = 0\.0: must be > 0"),            # Lemma 1
    (dict(sigma=0.0), r"sigma = 0\.0: must be > 0"),          # Eq. 41c
    (dict(sigma=-1.0), r"sigma = -1\.0: must be > 0"),
    (dict(eta=0.0), r"eta = 0\.0: must be > 0"),              # Eq. 30: reaching margin
    (dict(beta=0.0), r"beta = 0\.0: must be > 0"),            # Eq. 45
    (dict(delta_B=1.0), r"delta_B = 1\.0: must satisfy 0 <= delta_B < 1"),   # Eq. 39
    (dict(delta_B=1.5), r"delta_B = 1\.5: must satisfy 0 <= delta_B < 1"),
    (dict(delta_B=-0.1), r"delta_B = -0\.1: must be >= 0"),
    (dict(H=-1.0), r"H = -1\.0: must be >= 0"),
    (dict(a=float("nan")), r"a = nan: must be finite"),
    (dict(switching="sgn"), r"switching = 'sgn': must be 'sign' or 'tanh' or 'sat'"),
    (dict(switching="sat", phi=0.0), r"phi = 0\.0: must be > 0"),
    (dict(lam="fast"), r"lam = 'fast': must be a real number"),
])
def test_vsofc_refuses_parameters_violating_the_paper(kw, match):
    # Truth: the conditions stated in the paper (equation numbers beside each case).
    with pytest.raises(ControllerError, match=match):
        VSOFC(**kw)


@pytest.mark.parametrize("kw", [dict(kp=-1.0), dict(ki=-0.1), dict(kd=float("inf")),
                                dict(tracking_time=0.0)])
def test_pid_refuses_bad_gains(kw):
    with pytest.raises(ControllerError):
        PIDAntiWindup(**kw)


def test_controller_errors_are_value_errors():
    # Truth: the error convention of docs/develop.md.
    with pytest.raises(ValueError):
        VSOFC(lam=-1.0)
    assert issubclass(ControllerError, FlexslewError)


def test_switching_gain_formula():
    # Closed form, Eqs. 30/39: k = (H w + Pi |S| + delta_bar + eta) / (1 - delta_B).
    c = VSOFC(H=0.5, Pi=0.2, delta_bar=0.01, eta=0.03, delta_B=0.6)
    assert c.gain(w=2.0, S=-0.5) == pytest.approx((0.5 * 2.0 + 0.2 * 0.5 + 0.04) / 0.4)
    assert c.gain() == pytest.approx(0.04 / 0.4)


def test_engine_parameter_arrays():
    # Truth: the layout the compiled kernel reads (engine/_kernels.closed_loop docstring).
    b_hat = 0.05
    c = VSOFC(lam=0.7, lam0=1.5, a=0.1, d_star=0.2, H=0.3, Pi=0.4, delta_bar=0.01, eta=0.02,
              delta_B=0.5, switching="tanh", beta=30.0, compensator=True, sigma=0.8, w0=0.9,
              feedforward=False)
    assert list(c.as_array(b_hat)) == pytest.approx(
        [0.7, 1.5, 0.1, 0.2, 0.3, 0.4, 0.03, 2.0, 1.0, 30.0, 1.0, 0.8, 0.9, 0.0, 20.0, 0.05])
    sat = VSOFC(switching="sat", phi=0.04).as_array(b_hat)
    assert (sat[8], sat[9]) == (2.0, 25.0)              # the sat code and the slope 1 / phi
    p = PIDAntiWindup(kp=1.0, ki=0.1, kd=5.0, tracking_time=4.0)
    assert list(p.as_array(b_hat)[:4]) == [1.0, 0.1, 5.0, 0.25]
    assert PIDAntiWindup(anti_windup=False).as_array(b_hat)[3] == 0.0


def test_names():
    assert VSOFC().name == "VSOFC"
    assert VSOFC(compensator=True, switching="tanh").name == "VSOFC + SC (tanh)"
    assert VSOFC(compensator=True, switching="sat").name == "VSOFC + SC (sat)"
    assert PIDAntiWindup().name == "PID + AWC"
    assert PIDAntiWindup(anti_windup=False).name == "PID"


# --- the protocol and the registry (controllers/base.py) -----------------------------------------
import dataclasses  # noqa: E402

import numpy as np  # noqa: E402

from flexslew import FlexibleSpacecraft, ReferenceModel, Actuator, Uncertainty, simulate  # noqa
from flexslew.controllers import REGISTRY, Controller, get, kinds, register  # noqa: E402
from flexslew.controllers.base import KERNEL_CODES  # noqa: E402
from replay import replay  # noqa: E402  (tests/replay.py)


def test_registry_holds_the_shipped_controllers():
    from flexslew.controllers import LTIController, NumbaController, SuperTwisting
    assert set(REGISTRY) == {"pid", "vsofc", "lti", "super_twisting", "numba"}
    assert kinds() == ["lti", "numba", "pid", "super_twisting", "vsofc"]
    assert get("numba") is NumbaController
    assert get("pid") is PIDAntiWindup and get("vsofc") is VSOFC and get("lti") is LTIController
    assert get("super_twisting") is SuperTwisting
    for kind, cls in REGISTRY.items():
        assert cls.kind == kind and issubclass(cls, Controller)


def test_kernel_codes_match_the_kernel():
    from flexslew import _kernels as K
    assert KERNEL_CODES == {K.PID: "pid", K.VSOFC: "vsofc", K.LTI: "lti", K.PYTHON: "python",
                            K.STA: "super_twisting", K.NUMBA: "numba"}
    assert set(K._LAWS) == set(KERNEL_CODES)
    assert {cls.code for cls in REGISTRY.values()} == set(KERNEL_CODES) - {K.PYTHON}


@pytest.mark.parametrize("kind, near", [("vsofk", "vsofc"), ("PID", "pid"), ("pd", "pid")])
def test_unknown_kind_names_the_nearest(kind, near):
    with pytest.raises(ControllerError, match=rf"type = '{kind}': not a registered controller "
                                              rf"\(registered: lti, numba, pid, "
                                              rf"super_twisting, vsofc\); did you mean "
                                              rf"'{near}'\?"):
        get(kind)
    with pytest.raises(ControllerError, match=r"type = 3: not a registered"):
        get(3)


def test_register_refuses_malformed_classes():
    class NotData(Controller):
        kind = "x"
        code = 0
    with pytest.raises(ControllerError, match="must be a dataclass subclassing"):
        register(NotData)
    with pytest.raises(ControllerError, match="must be a dataclass subclassing"):
        register(dataclasses.dataclass(type("Plain", (), {"kind": "plain"})))

    @dataclasses.dataclass(frozen=True)
    class BadKind(Controller):
        kind = "not a name"
        code = 0
    with pytest.raises(ControllerError, match=r"BadKind\.kind = 'not a name': must be a name"):
        register(BadKind)

    @dataclasses.dataclass(frozen=True)
    class Taken(Controller):
        kind = "vsofc"
        code = 1
    with pytest.raises(ControllerError, match="already registered by VSOFC"):
        register(Taken)

    @dataclasses.dataclass(frozen=True)
    class NoLaw(Controller):
        kind = "nolaw"
        code = 7
    with pytest.raises(ControllerError, match=r"NoLaw\.code = 7: must name a law of the "
                                              r"compiled kernel, one of \[0, 1, 2, 3, 4, 5\]"):
        register(NoLaw)
    assert set(REGISTRY) == {"pid", "vsofc", "lti", "super_twisting", "numba"}   # none half-done


_VARIANTS = [
    PIDAntiWindup(kp=1.6, ki=0.02, kd=11.0, tracking_time=2.0),
    PIDAntiWindup(kp=1.6, ki=0.02, kd=11.0, anti_windup=False),
    VSOFC(lam=0.6, delta_bar=0.004, compensator=True, switching="tanh", a=0.2, d_star=0.01,
          H=0.1, w0=0.05),
    VSOFC(lam=0.6, delta_bar=0.004, compensator=True, a=0.2, d_star=0.01, H=0.1, Pi=0.05),
    VSOFC(lam=0.6, delta_bar=0.004, switching="tanh", feedforward=False),
]


@pytest.mark.parametrize("c", _VARIANTS, ids=lambda c: f"{c.kind}:{c.name}")
def test_parameters_round_trip(c):
    assert type(c)(**c.parameters()) == c
    assert len(c.initial_state()) == c.n_states


@pytest.mark.parametrize("c", _VARIANTS, ids=lambda c: f"{c.kind}:{c.name}")
def test_python_step_is_the_compiled_law(c):
    # Truth: the controller alone, its protocol step (output, then update with the applied
    # torque) fed the measured outputs, reference and applied torques that the compiled closed
    # loop recorded: it must give the kernel's commanded torque and channels at every sample.
    # (Replayed open loop, so a rounding difference cannot grow through the plant; 1e-12.)
    plant = FlexibleSpacecraft.paper()
    dt = 1e-3
    r = simulate(plant, c, reference=ReferenceModel(bandwidth=0.3, damping=1.0), duration=4.0,
                 dt=dt, actuator=Actuator(rate_limit=1.0), uncertainty=Uncertainty.paper(),
                 seed=2)
    uc, chs = replay(c, r, plant.nominal_input_gain(), dt)
    rec = np.full((r.t.size, max(len(c.channels), 1)), np.nan)
    for k, ch in enumerate(chs):
        assert len(ch) == len(c.channels)
        rec[k, :len(ch)] = ch
    assert np.any(r.torque != r.torque_command)        # saturation or rate limit acted
    scale = np.max(np.abs(r.torque_command))
    np.testing.assert_allclose(uc, r.torque_command, rtol=0, atol=1e-12 * scale)
    assert list(r.channels) == list(c.channels)
    for i, name in enumerate(c.channels):          # every recorded channel, by name
        np.testing.assert_allclose(rec[:, i], r.channels[name], rtol=0,
                                   atol=1e-12 * max(1.0, np.max(np.abs(rec[:, i]))),
                                   err_msg=name)
    if "S" in c.channels:
        np.testing.assert_array_equal(r.S, r.channels["S"])
        np.testing.assert_array_equal(r.gamma, r.channels["gamma"])
    else:
        assert np.all(np.isnan(r.S)) and np.all(r.gamma == 0.0)


def test_register_refuses_a_controller_without_the_protocol_methods():
    import dataclasses

    from flexslew.controllers.base import Controller, PythonController, register
    from flexslew.errors import ControllerError

    @dataclasses.dataclass(frozen=True)
    class NoLaw(PythonController):
        kind = "no_law_for_this_test"

    with pytest.raises(ControllerError, match="NoLaw: must define output, update"):
        register(NoLaw)

    @dataclasses.dataclass(frozen=True)
    class NoArray(Controller):
        kind = "no_array_for_this_test"
        code = 1

        def output(self, x, signals, b_hat, dt):
            return 0.0, ()

        def update(self, x, signals, b_hat, u_c, T, dt):
            return x

    with pytest.raises(ControllerError, match="NoArray: must define as_array"):
        register(NoArray)
    assert set(REGISTRY) == {"pid", "vsofc", "lti", "super_twisting", "numba"}   # none half-done
