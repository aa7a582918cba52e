"""Issue 11: commands reach the engine (simulate / simulate_batch ``command``, ``command_mode``)."""

import math
import warnings

import numpy as np
import pytest

from flexslew import FlexibleSpacecraft
from flexslew.actuator import Actuator
from flexslew.command import (BangBang, Cycloidal, SCurve, SineScan, Step, TorqueWarning, Versine,
                              shaped)
from flexslew.controllers import PIDAntiWindup, VSOFC
from flexslew.engine import Sample, simulate, simulate_batch
from flexslew.errors import SimulationError
from flexslew.metrics import METRIC_KEYS
from flexslew.reference import ReferenceModel
from flexslew.shaping import zvd
from flexslew.tuning import tune

PLANT = FlexibleSpacecraft(1200.0, [18.0, 6.5, 2.1], [0.9, 2.6, 7.1], [0.005, 0.005, 0.01])
DT, DUR = 0.01, 60.0
PID = PIDAntiWindup(kp=30.0, ki=0.0, kd=400.0)
# the user's case gains (flexslew.tuning.tune, as tests/test_user_case.py derives them)
VS = VSOFC(**tune(PLANT, torque_limit=0.2, target=math.radians(30.0), disturbance_bound=0.01,
                  delta_B=0.2).vsofc)
SH = zvd(1.05, 0.005)
ACT = Actuator(torque_limit=0.2)


def _run(controller=PID, **kw):
    kw.setdefault("duration", DUR)
    kw.setdefault("dt", DT)
    kw.setdefault("actuator", ACT)
    return simulate(PLANT, controller, **kw)


def test_none_and_step_give_todays_run_bit_for_bit():
    # truth: command=None is today's run; Step(target) is the same manoeuvre, so every series
    # and every metric must be identical (same arithmetic, the shaper realised on the grid)
    ref = ReferenceModel.degrees(30.0)
    for shaper in (None, SH):
        a = _run(reference=ref, shaper=shaper)
        b = _run(reference=ref, shaper=shaper, command=Step(ref.target))
        assert a == b
        np.testing.assert_equal(a.metrics(), b.metrics())   # NaN equals NaN here
        assert a.manoeuvre.end_time == (0.0 if shaper is None else SH.duration)


def test_direct_mode_is_the_command_with_torque_feedforward():
    # truth: the closed forms of the profile, sampled at t_k = k dt, and T_m = J theta_d''
    cmd = SCurve.from_torque(math.radians(30.0), 0.2, PLANT.J, max_rate=0.01, max_jerk=1e-4)
    r = _run(command=cmd, command_mode="direct")
    th, rt, ac = cmd.sample(np.arange(round(DUR / DT) + 1) * DT)
    np.testing.assert_array_equal(r.theta_ref, th)
    np.testing.assert_array_equal(r.command, th)
    np.testing.assert_array_equal(r.theta_ref_rate, rt)
    np.testing.assert_allclose(r.torque_ref, PLANT.J * ac, rtol=1e-15, atol=0)
    assert r.manoeuvre is cmd and r.reference.target == cmd.final


def test_auto_is_direct_for_a_profile_and_reference_model_when_asked():
    # truth: "auto" = "direct" for a smooth command; "reference_model" equals the reference
    # model's own response to the sampled command (a second computation of it)
    cmd = Versine.from_torque(math.radians(30.0), 0.2, PLANT.J)
    a = _run(command=cmd)
    d = _run(command=cmd, command_mode="direct")
    assert a == d
    ref = ReferenceModel.degrees(30.0)
    m = _run(command=cmd, command_mode="reference_model", reference=ref)
    th = cmd.on_grid(round(DUR / DT), DT)[0]
    want = ref.trajectory(PLANT, th, DT)
    np.testing.assert_array_equal(m.theta_ref, want["theta_m"])
    np.testing.assert_array_equal(m.torque_ref, want["T_m"])


def test_a_shaper_shapes_the_command():
    # truth: the engine's command series is shaped(command, shaper) sampled on the grid
    cmd = Versine.from_torque(math.radians(30.0), 0.2, PLANT.J)
    r = _run(command=cmd, shaper=SH)
    want = shaped(cmd, SH).on_grid(round(DUR / DT), DT)
    np.testing.assert_array_equal(r.command, want[0])
    np.testing.assert_array_equal(r.theta_ref_rate, want[1])
    assert r.manoeuvre.end_time == pytest.approx(cmd.end_time + SH.duration, rel=1e-15)


def test_cache_keys_on_the_command():
    # truth: two commands run back to back each get their own reference (their closed form)
    n = round(DUR / DT)
    for deg in (30.0, 20.0, 30.0):
        cmd = Versine.from_torque(math.radians(deg), 0.2, PLANT.J)
        r = _run(command=cmd)
        np.testing.assert_array_equal(r.theta_ref, cmd.on_grid(n, DT)[0])
    ref = ReferenceModel.degrees(30.0)
    via = ref.trajectory(PLANT, cmd.on_grid(n, DT)[0], DT)["T_m"]
    for mode in ("direct", "reference_model", "direct"):
        r = _run(command=cmd, command_mode=mode, reference=ref)
        want = PLANT.J * cmd.on_grid(n, DT)[2] if mode == "direct" else via
        np.testing.assert_array_equal(r.torque_ref, want)


def test_feedforward_tracks_closer_than_the_reference_model():
    # truth (physics): with T_m = J theta_d'' the VSOFC follows the profile itself; through the
    # reference model it follows a filtered, lagging copy -- the error to the command is larger
    cmd = SCurve.from_torque(math.radians(30.0), 0.2, PLANT.J, max_rate=0.01, max_jerk=1e-4)
    keys = ("command_error_max_deg",)
    d = _run(VS, command=cmd, command_mode="direct", duration=200.0).metrics(*keys)
    m = _run(VS, command=cmd, command_mode="reference_model", duration=200.0,
             reference=ReferenceModel.degrees(30.0, bandwidth=0.05)).metrics(*keys)
    assert d["command_error_max_deg"] < 0.5 * m["command_error_max_deg"]


def test_batch_row_equals_the_single_run_with_registry_metrics():
    # truth: a batch row is its single run (same arithmetic), registry metrics included
    cmd = SCurve.from_torque(math.radians(30.0), 0.2, PLANT.J, max_rate=0.01, max_jerk=1e-4)
    keys = ["tracking_rms_deg", "tracking_max_deg", "hold_entry_time_s", "hold_error_rms_deg",
            "hold_jitter_pp_deg", "peak_torque_rate_Nm_s", "residual_energy"]
    params = {"tolerance_deg": 0.05, "window_start_s": 50.0, "residual_after_s": 45.0}
    samples = [Sample(actuator=ACT, seed=s) for s in (0, 1, 2)]
    b = simulate_batch(PLANT, VS, samples, duration=DUR, dt=DT, command=cmd, metrics=keys,
                       metric_params=params, residual_after=45.0)
    r = _run(VS, command=cmd, residual_after=45.0)
    want = {**r.metrics(), **r.metrics(*[k for k in keys if k != "residual_energy"],
                                       **{k: v for k, v in params.items()
                                          if k != "residual_after_s"})}
    assert set(b.metrics) == set(METRIC_KEYS) | set(keys)
    for j in range(3):
        np.testing.assert_equal(b.row(j), want)       # bit for bit (NaN equals NaN)


def test_a_scan_has_no_step_metrics_but_absolute_ones():
    # truth: a zero-net scan has no 2 % band (NaN), its final error is |theta(end)|
    scan = SineScan(math.radians(5.0), 0.05, cycles=2)    # asks 0.29 N m: a 0.5 N m wheel
    big = Actuator(torque_limit=0.5)
    r = _run(VS, command=scan, duration=260.0, actuator=big)
    b = simulate_batch(PLANT, VS, [Sample(actuator=big)], duration=260.0, dt=DT, command=scan)
    row = b.row(0)
    for k in ("settling_time_s", "overshoot_pct", "pointing_rms_deg"):
        assert math.isnan(row[k])
    assert row["final_error_deg"] == pytest.approx(abs(math.degrees(r.theta[-1])), rel=1e-12)
    assert r.metrics("tracking_max_deg")["tracking_max_deg"] < 0.5


@pytest.mark.parametrize("cmd", [SineScan(math.radians(5.0), 0.05, cycles=2),
                                 Cycloidal(0.0, 20.0)], ids=["scan", "zero_slew"])
def test_a_command_ending_at_zero_is_measured_against_zero_by_a_single_run_too(cmd):
    # truth: the batch row (simulate_batch measures against the command's hold, 0 here). The
    # single run's reference keeps its default target (a ReferenceModel cannot target 0), and
    # its metrics measured against that 60 deg once (found by a red-team pass)
    big = Actuator(torque_limit=0.5)
    r = _run(VS, command=cmd, duration=260.0, actuator=big)
    b = simulate_batch(PLANT, VS, [Sample(actuator=big)], duration=260.0, dt=DT, command=cmd)
    assert r.hold == 0.0 and r.reference.target != 0.0
    np.testing.assert_equal(r.metrics(), b.row(0))              # bit for bit, NaN equals NaN
    np.testing.assert_equal(r.metrics(*METRIC_KEYS), b.row(0))
    assert r.metrics()["final_error_deg"] == pytest.approx(abs(math.degrees(r.theta[-1])),
                                                          rel=1e-12)
    assert math.isnan(r.metrics()["overshoot_pct"])


def test_a_profile_back_to_zero_up_to_rounding_holds_at_zero():
    # found by a review: a +-5 deg sine profile ends at -2.1e-17 rad; simulate then raised
    # "target = -2.1e-17 rad: below 1e-09 rad" after the run, and the batch reported an
    # overshoot of 7.9e16 % (relative to the rounding); both now hold at 0 (Command.hold)
    from flexslew.command import MIN_TARGET, Profile

    t = np.linspace(0.0, 20.0, 201)
    cmd = Profile(t, math.radians(5.0) * np.sin(2 * np.pi * t / 20.0))
    assert 0.0 < abs(cmd.final) < MIN_TARGET and cmd.hold == 0.0
    kw = dict(duration=30.0, dt=DT, command=cmd, command_mode="direct", actuator=ACT)
    r = simulate(PLANT, PID, **kw)
    b = simulate_batch(PLANT, PID, [Sample(actuator=ACT)], **{k: v for k, v in kw.items()
                                                              if k != "actuator"})
    assert r.hold == 0.0
    np.testing.assert_equal(r.metrics(), b.row(0))
    assert math.isnan(b.row(0)["overshoot_pct"])


def test_metrics_of_another_command_measure_against_its_hold():
    # truth: the definitions, from the recorded angle: |theta_N - hold| and the overshoot past
    # the given command's final angle, not the run's
    r = _run(PID)
    for hold in (0.5, -1.0):
        m = r.metrics(*METRIC_KEYS, command=Step(hold))
        assert m["final_error_deg"] == pytest.approx(abs(math.degrees(r.theta[-1] - hold)),
                                                     rel=1e-12)
        peak = (r.theta * math.copysign(1.0, hold)).max()
        assert m["overshoot_pct"] == pytest.approx(max(0.0, (peak - abs(hold)) / abs(hold) * 100),
                                                   rel=1e-12, abs=1e-12)
    np.testing.assert_equal(r.metrics(*METRIC_KEYS, command=Step(r.hold)), r.metrics())


def test_torque_warning_before_the_run():
    # truth: the minimum-time bang-bang at 0.2 N m asks 0.2 / 0.15 = 1.33x a 0.15 N m wheel
    bb = BangBang.from_torque(math.radians(30.0), 0.2, PLANT.J, margin=1.0)
    with pytest.warns(TorqueWarning, match=r"0\.2 N m.*0\.15 N m \(1\.33 x\)"):
        _run(command=bb, actuator=Actuator(torque_limit=0.15), duration=1.0)
    with pytest.warns(TorqueWarning, match=r"1\.33 x"):
        simulate_batch(PLANT, PID, [Sample(actuator=Actuator(torque_limit=0.15))],
                       duration=1.0, dt=DT, command=bb)
    with warnings.catch_warnings():
        warnings.simplefilter("error", TorqueWarning)
        _run(command=bb, duration=1.0)                     # 0.2 N m wheel: exactly enough
        _run(command=Step(0.5), duration=1.0)              # a step: the reference model's


@pytest.mark.parametrize("kw, match", [
    (dict(command="scurve"), "command = 'scurve': must be a flexslew.command.Command"),
    (dict(command=Step(0.5), command_mode="direct"), "impulse"),
    (dict(command_mode="direct"), "without a command"),
    (dict(command=Versine(0.5, 10.0), command_mode="feedforward"), "command_mode = 'feedforward'"),
    (dict(command=Versine(0.5, 10.0, start=0.1)), r"command: starts at theta = 0.1 rad"),
])
def test_bad_command_arguments(kw, match):
    with pytest.raises(SimulationError, match=match):
        _run(duration=1.0, **kw)


def test_batch_metric_arguments_are_checked():
    s = [Sample()]
    with pytest.raises(SimulationError, match="not a registered metric"):
        simulate_batch(PLANT, PID, s, duration=1.0, dt=DT, metrics=["tracking_rms"])
    with pytest.raises(SimulationError, match="'tolerance' is not a parameter"):
        simulate_batch(PLANT, PID, s, duration=1.0, dt=DT, metrics=["hold_entry_time_s"],
                       metric_params={"tolerance": 0.01})
    with pytest.raises(SimulationError, match="must be a list"):
        simulate_batch(PLANT, PID, s, duration=1.0, dt=DT, metrics="tracking_rms_deg")
    # a value is checked even when no metric asked for takes it (found by a red-team pass:
    # these were accepted and ignored, where SimResult.metrics refuses them)
    for value, match in (("x", "metric_params.tolerance_deg = 'x': must be a number"),
                         (-1.0, "metric_params.tolerance_deg = -1.0: must be > 0")):
        with pytest.raises(SimulationError, match=match):
            simulate_batch(PLANT, PID, s, duration=1.0, dt=DT,
                           metric_params={"tolerance_deg": value})


def test_samples_with_their_own_commands():
    # truth: each row equals the single run of its own command, in the samples' order, and a
    # sample without one takes the batch's command
    cmds = [Versine.from_torque(math.radians(d), 0.2, PLANT.J) for d in (30.0, 20.0)]
    base = SCurve.from_torque(math.radians(30.0), 0.2, PLANT.J, max_rate=0.01, max_jerk=1e-4)
    samples = [Sample(actuator=ACT, command=cmds[0]), Sample(actuator=ACT),
               Sample(actuator=ACT, command=cmds[1]), Sample(actuator=ACT, command=cmds[0])]
    keys = ["tracking_max_deg"]
    b = simulate_batch(PLANT, VS, samples, duration=DUR, dt=DT, command=base, metrics=keys)
    for j, c in enumerate([cmds[0], base, cmds[1], cmds[0]]):
        r = _run(VS, command=c)
        np.testing.assert_equal(b.row(j), {**r.metrics(), **r.metrics(*keys)})
    with pytest.raises(SimulationError, match="impulse"):
        Sample(command=Step(0.5), command_mode="direct")


def test_a_manoeuvre_ending_after_the_run_is_said():
    # a command still under way at the run's end: a ShortRunWarning with both times, not a
    # silently "settled" or "failed" slew (a cycloidal slew sized from a tiny rate limit lasts
    # ~1e225 s)
    from flexslew.command import Cycloidal
    from flexslew.errors import ShortRunWarning

    plant = FlexibleSpacecraft.paper()
    with pytest.warns(ShortRunWarning, match=r"ends at t = 30 s, after the run's 10 s"):
        simulate(plant, VSOFC(compensator=True), duration=10.0,
                 command=Cycloidal.for_duration(math.radians(10), 30.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error", ShortRunWarning)
        simulate(plant, VSOFC(compensator=True), duration=10.0,
                 command=Cycloidal.for_duration(math.radians(1), 5.0))


def test_a_shaped_command_is_built_once_for_repeated_runs():
    # its peaks (a dense search, ~30 ms for a shaped S-curve) were recomputed by every run's
    # torque check; the shaped command is now kept by value: same object, same bits as with
    # the caches off
    from flexslew import _cache

    plant = FlexibleSpacecraft.paper()
    cmd = SCurve.from_torque(math.radians(20), 0.5, plant.J, max_jerk=math.radians(0.45))
    law = VSOFC(compensator=True, switching="tanh")
    a = simulate(plant, law, command=cmd, shaper=zvd(3.0, 0.004), duration=20.0)
    b = simulate(plant, law, command=cmd, shaper=zvd(3.0, 0.004), duration=20.0)
    assert a.manoeuvre is b.manoeuvre
    with _cache.disabled():
        c = simulate(plant, law, command=cmd, shaper=zvd(3.0, 0.004), duration=20.0)
    assert c.manoeuvre is not a.manoeuvre
    assert np.array_equal(a.theta, c.theta) and np.array_equal(a.torque, c.torque)
