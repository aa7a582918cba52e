"""Tests of the metric registry ``flexslew.metrics.METRICS``: the new metrics on synthetic series
with closed-form answers, properties (hypothesis), the edge cases the docs decide, the ten kernel
keys bit for bit on real runs, the ``[metrics]`` table, and docs/metrics.md being current."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from doctables import assert_quoted
from flexslew import metrics as fm
from flexslew.command import Step, shaped
from flexslew.errors import FlexslewError, ScenarioError, SimulationError
from flexslew.metrics import (METRIC_KEYS, METRICS, Metric, MetricSpec, Param, compute_metrics,
                              evaluate, get_metric, parse_metrics_table, register_metric)

ROOT = Path(__file__).resolve().parents[1]


def grid(duration, dt):
    n = int(round(duration / dt))
    return np.arange(n + 1) * dt


def ev(key, **series_and_params):
    series = {k: v for k, v in series_and_params.items() if isinstance(v, np.ndarray)}
    params = {k: v for k, v in series_and_params.items() if not isinstance(v, np.ndarray)}
    return evaluate((key,), series, params)[key]


# ------------------------------------------------------------------ closed forms
@pytest.mark.parametrize("A", [0.001, 0.3, 2.0])
def test_sine_rms_max_and_peak_to_peak(A):
    # Truth: theta = hold + A sin(w t) sampled 400 times per period over whole periods, window
    # [0, P*m - dt]: the discrete mean of sin^2 over whole periods is exactly 1/2, so
    # RMS = A/sqrt(2); the grid holds the crests (400 divisible by 4): max = A, p-p = 2A.
    P, n = 2.0, 400
    dt = P / n
    t = grid(10 * P, dt)
    hold = 0.2
    th = np.radians(hold + A * np.sin(2 * np.pi * t / P))
    w = dict(t=t, theta=th, hold_deg=hold, window_start_s=0.0, window_end_s=3 * P - dt)
    assert ev("hold_error_rms_deg", **w) == pytest.approx(A / math.sqrt(2), rel=1e-9)
    assert ev("hold_error_max_deg", **w) == pytest.approx(A, rel=1e-9)
    assert ev("hold_jitter_pp_deg", **{k: v for k, v in w.items() if k != "hold_deg"}) == \
        pytest.approx(2 * A, rel=1e-9)
    # the same error as tracking error against theta_ref over [0, end_time_s]
    ref = np.radians(np.full_like(t, hold))
    tr = dict(t=t, theta=th, theta_ref=ref, end_time_s=3 * P - dt)
    assert ev("tracking_rms_deg", **tr) == pytest.approx(A / math.sqrt(2), rel=1e-9)
    assert ev("tracking_max_deg", **tr) == pytest.approx(A, rel=1e-9)
    cm = dict(t=t, theta=th, command=ref, end_time_s=3 * P - dt)
    assert ev("command_error_rms_deg", **cm) == pytest.approx(A / math.sqrt(2), rel=1e-9)


@pytest.mark.parametrize("c, r, tol", [(1.0, 0.1, 0.05), (0.5, 0.02, 0.01), (2.0, 1.0, 1.5)])
def test_ramp_enters_the_band_at_the_computed_time(c, r, tol):
    # Truth: theta - hold = c - r (t - end) after the manoeuvre's end, clipped at 0; it is within
    # tol from t* = (c - tol)/r after the end on, so the first sample inside is in [t*, t* + dt]
    # (t* may fall on a sample, where rounding decides the side).
    dt, end, hold = 1e-3, 2.5, 30.0
    t = grid(end + 2 * c / r, dt)
    e = np.clip(c - r * (t - end), 0.0, None)
    e[t < end] = 5.0                          # far outside before the end: not counted
    th = np.radians(hold + e)
    got = ev("hold_entry_time_s", t=t, theta=th, tolerance_deg=tol, end_time_s=end, hold_deg=hold)
    ts = (c - tol) / r
    assert ts - 1e-9 <= got <= ts + dt + 1e-9


@pytest.mark.parametrize("e0, a, tol", [(1.0, 0.5, 0.01), (0.3, 2.0, 1e-4), (5.0, 0.05, 1.0)])
def test_exponential_decay_crosses_the_tolerance_at_ln_ratio_over_a(e0, a, tol):
    # Truth: |e| = e0 exp(-a t) with a sign flip every sample (it must be absolute): within tol
    # from t* = ln(e0/tol)/a on; the first sample inside is within one sample of t*.
    dt = 1e-2
    t = grid(2 * math.log(e0 / tol) / a, dt)
    sign = np.where(np.arange(t.size) % 2, -1.0, 1.0)
    th = np.radians(-10.0 + sign * e0 * np.exp(-a * t))
    got = ev("hold_entry_time_s", t=t, theta=th, tolerance_deg=tol, end_time_s=0.0,
             hold_deg=-10.0)
    assert abs(got - math.log(e0 / tol) / a) <= dt


def test_peak_torque_rate_of_a_ramp_and_a_jump():
    # Truth: T rises at 0.3 N m/s, then jumps by 0.2 N m between two samples on the ramp: peak
    # rate (0.2 + 0.3 dt)/dt = 200.3 N m/s at dt = 1e-3; without the jump, 0.3.
    dt = 1e-3
    t = grid(2.0, dt)
    T = np.minimum(0.3 * t, 0.45)
    assert ev("peak_torque_rate_Nm_s", t=t, torque=T) == pytest.approx(0.3, rel=1e-9)
    T[1500:] += 0.2
    assert ev("peak_torque_rate_Nm_s", t=t, torque=T) == pytest.approx((0.2 + 0.3 * dt) / dt,
                                                                       rel=1e-9)
    # uneven samples: rates 1/0.5 = 2 and 1/0.1 = 10 N m/s -> 10 (each step over its own dt)
    t3, T3 = np.array([0.0, 0.5, 0.6]), np.array([0.0, 1.0, 2.0])
    assert ev("peak_torque_rate_Nm_s", t=t3, torque=T3) == pytest.approx(10.0)
    with pytest.raises(SimulationError, match="t: must increase strictly"):
        ev("peak_torque_rate_Nm_s", t=np.array([0.0, 0.5, 0.5]), torque=T3)


# ------------------------------------------------------------------ properties
errors = st.lists(st.floats(-10.0, 10.0, allow_nan=False), min_size=2, max_size=60)


@settings(max_examples=60, deadline=None)
@given(e=errors, hold=st.floats(-90, 90))
def test_rms_le_max_and_pp_le_twice_max(e, hold):
    # Truth: sqrt(mean e^2) <= max |e|; max - min <= 2 max |e| (both ends within max |e|).
    t = np.arange(len(e)) * 0.1
    th = np.radians(hold + np.asarray(e))
    p = dict(t=t, theta=th, hold_deg=hold, window_start_s=0.0)
    rms, mx = ev("hold_error_rms_deg", **p), ev("hold_error_max_deg", **p)
    pp = ev("hold_jitter_pp_deg", t=t, theta=th, window_start_s=0.0)
    slack = 1e-9 * (1 + abs(hold))           # deg -> rad -> deg rounding
    assert rms <= mx + slack
    assert pp <= 2 * mx + 2 * slack
    assert mx <= max(abs(x) for x in e) + slack


@settings(max_examples=60, deadline=None)
@given(e=errors, tols=st.lists(st.floats(1e-3, 12.0), min_size=2, max_size=5))
def test_entry_time_is_monotone_in_the_tolerance(e, tols):
    # Truth: a wider band contains a narrower one, so theta stays in it from an earlier (or the
    # same) sample on; never holding a wide band implies never holding a narrower one.
    t = np.arange(len(e)) * 0.1
    th = np.radians(np.asarray(e))
    got = [ev("hold_entry_time_s", t=t, theta=th, tolerance_deg=x, end_time_s=0.0, hold_deg=0.0)
           for x in sorted(tols)]
    for narrow, wide in zip(got, got[1:]):
        if math.isnan(wide):
            assert math.isnan(narrow)
        elif not math.isnan(narrow):
            assert wide <= narrow


# ------------------------------------------------------------------ edge cases
T1 = grid(10.0, 0.1)
TH1 = np.radians(np.where(T1 < 5, 1.0, 0.0))


@pytest.mark.parametrize("start, end", [(10.5, math.inf), (20.0, 30.0), (3.0, 10.5),
                                        (3.01, 3.09)])
def test_window_not_measured_is_nan(start, end):
    # Decided: a window after the run, ending after it, or holding no sample is NaN.
    p = dict(t=T1, theta=TH1, window_start_s=start, window_end_s=end)
    assert math.isnan(ev("hold_jitter_pp_deg", **p))
    assert math.isnan(ev("hold_error_rms_deg", hold_deg=0.0, **p))


def test_windows_include_their_bounds_and_inf_is_the_run_end():
    # By hand: [5, 10] holds the 51 zero samples; [4.9, 10] adds one sample of 1 deg: p-p 1.
    p = dict(t=T1, theta=TH1)
    assert ev("hold_jitter_pp_deg", window_start_s=5.0, window_end_s=10.0, **p) == 0.0
    assert ev("hold_jitter_pp_deg", window_start_s=4.9, **p) == pytest.approx(1.0)
    assert ev("hold_error_rms_deg", window_start_s=4.9, hold_deg=0.0, **p) == \
        pytest.approx(math.sqrt(1 / 52))


def test_manoeuvre_end_after_the_run_is_nan_and_inf_means_the_whole_run():
    ref = np.zeros_like(T1)
    assert math.isnan(ev("tracking_rms_deg", t=T1, theta=TH1, theta_ref=ref, end_time_s=11.0))
    assert ev("tracking_max_deg", t=T1, theta=TH1, theta_ref=ref, end_time_s=math.inf) == \
        pytest.approx(1.0)
    assert ev("tracking_max_deg", t=T1, theta=TH1, theta_ref=ref, end_time_s=4.0) == \
        pytest.approx(1.0)
    for end in (11.0, math.inf):
        assert math.isnan(ev("hold_entry_time_s", t=T1, theta=TH1, tolerance_deg=0.5,
                             end_time_s=end, hold_deg=0.0))
    # By hand: outside (1 deg) until t = 4.9, inside from 5.0: entry 5.0 - 2.0 = 3.0 s after an
    # end at 2 s; already inside at an end of 7 s: 0; never inside a 0.5 deg band about 1 deg.
    kw = dict(t=T1, theta=TH1, tolerance_deg=0.5, hold_deg=0.0)
    assert ev("hold_entry_time_s", end_time_s=2.0, **kw) == pytest.approx(3.0)
    assert ev("hold_entry_time_s", end_time_s=7.0, **kw) == 0.0
    assert math.isnan(ev("hold_entry_time_s", t=T1, theta=TH1, tolerance_deg=0.5,
                         end_time_s=0.0, hold_deg=1.0))


def test_bad_parameters_name_the_parameter():
    with pytest.raises(SimulationError, match="tolerance_deg not given"):
        ev("hold_entry_time_s", t=T1, theta=TH1, end_time_s=0.0, hold_deg=0.0)
    with pytest.raises(SimulationError, match="tolerance_deg = -0.1: must be > 0"):
        ev("hold_entry_time_s", t=T1, theta=TH1, tolerance_deg=-0.1, end_time_s=0.0,
           hold_deg=0.0)
    with pytest.raises(SimulationError, match="tolerance_deg = True"):
        ev("hold_entry_time_s", t=T1, theta=TH1, tolerance_deg=True, end_time_s=0.0,
           hold_deg=0.0)
    with pytest.raises(SimulationError, match="window_end_s = 1.0: must be >= window_start_s"):
        ev("hold_jitter_pp_deg", t=T1, theta=TH1, window_start_s=2.0, window_end_s=1.0)
    with pytest.raises(SimulationError, match="hold_deg not given: it comes from the run"):
        ev("hold_error_rms_deg", t=T1, theta=TH1, window_start_s=2.0)
    with pytest.raises(SimulationError, match="tolerence_deg.*did you mean 'tolerance_deg'"):
        evaluate(("hold_entry_time_s",), {"t": T1, "theta": TH1}, {"tolerence_deg": 0.1})
    with pytest.raises(SimulationError, match="none of the metrics asked for.*parameter of "
                                              "hold_entry_time_s"):
        evaluate(("tracking_rms_deg",), {"t": T1, "theta": TH1, "theta_ref": TH1},
                 {"tolerance_deg": 0.1, "end_time_s": 1.0})
    with pytest.raises(SimulationError, match="series 'theta_ref': missing"):
        evaluate(("tracking_rms_deg",), {"t": T1, "theta": TH1}, {"end_time_s": 1.0})
    with pytest.raises(SimulationError, match=r"theta\[3\] = nan"):
        bad = TH1.copy()
        bad[3] = np.nan
        ev("hold_jitter_pp_deg", t=T1, theta=bad, window_start_s=0.0)
    with pytest.raises(SimulationError, match="theta.*one value per sample"):
        ev("hold_jitter_pp_deg", t=T1, theta=TH1[:-1], window_start_s=0.0)


def test_a_command_gives_the_end_time_and_the_hold_angle():
    # Truth: Step(target).end_time = 0 and final = target, so hold_entry_time_s with command=
    # equals the call with those two numbers.
    th = np.radians(np.where(T1 < 5, 1.0, 0.0) + 20.0)
    via_cmd = evaluate(("hold_entry_time_s",), {"t": T1, "theta": th}, {"tolerance_deg": 0.5},
                       command=Step(math.radians(20.0)))
    plain = ev("hold_entry_time_s", t=T1, theta=th, tolerance_deg=0.5, end_time_s=0.0,
               hold_deg=20.0)
    assert via_cmd["hold_entry_time_s"] == plain == pytest.approx(5.0)
    with pytest.raises(SimulationError, match="must be a flexslew.command.Command"):
        evaluate(("hold_entry_time_s",), {"t": T1, "theta": th}, {"tolerance_deg": 0.5},
                 command=20.0)


# ------------------------------------------------------------------ the registry
def test_registry_holds_the_ten_kernel_keys_first_and_every_row_is_documented():
    assert tuple(METRICS)[:10] == METRIC_KEYS
    assert {k for k, m in METRICS.items() if m.kernel} == set(METRIC_KEYS)
    for m in METRICS.values():
        assert m.formula and m.window and m.unit
        assert set(m.needs) <= set(fm.SERIES_NAMES + fm.RUN_INPUTS)


def test_get_metric_names_the_nearest_key():
    assert get_metric("hold_entry_time_s") is METRICS["hold_entry_time_s"]
    with pytest.raises(FlexslewError, match="did you mean 'settling_time_s'"):
        get_metric("setling_time_s")
    with pytest.raises(FlexslewError, match="not a registered metric"):
        get_metric(3)


@pytest.fixture
def user_metric():
    m = register_metric(Metric(
        key="peak_rate_deg_s", unit="deg_s", needs=("theta_rate",), params=(),
        formula="max |θ'|", window="whole run",
        function=lambda s, p: float(np.degrees(np.max(np.abs(s["theta_rate"]))))))
    yield m
    fm._METRICS.pop(m.key)


def test_a_user_metric_is_computed_and_named_by_a_requirement(user_metric):
    # Truth: the docs example: max |theta'| in deg/s of a known rate series.
    rate = np.radians(np.array([0.0, -3.0, 2.0]))
    assert evaluate(("peak_rate_deg_s",), {"theta_rate": rate})["peak_rate_deg_s"] == \
        pytest.approx(3.0)
    assert get_metric("peak_rate_deg_s") is user_metric
    assert "peak_rate_deg_s" in MetricSpec({}).keys()


@pytest.mark.parametrize("fields, match", [
    (dict(key="settling_time_s", unit="s"), "already registered"),
    (dict(key="Bad-Key_s", unit="s"), "snake_case"),
    (dict(key="my_metric", unit="deg"), "must end with '_deg'"),
    (dict(key="my_thing_deg", unit="deg", needs=("thetta",)), "did you mean 'theta'"),
    (dict(key="my_thing_deg", unit="deg", needs=()), "non-empty tuple"),
    (dict(key="my_thing_deg", unit="deg", params=("tol",)), "tuple of"),
    (dict(key="my_thing_deg", unit="deg", params=(Param("tolerance_deg", "rad", "x"),)),
     "declared by another metric"),
    (dict(key="my_thing_deg", unit="deg", formula=" "), "formula must be"),
    (dict(key="my_thing_deg", unit="deg", function=None), "must be callable"),
])
def test_register_refuses_bad_metrics(fields, match):
    base = dict(key="x_deg", unit="deg", needs=("theta",), params=(), formula="f",
                window="w", function=lambda s, p: 0.0)
    base.update(fields)
    n = len(METRICS)
    with pytest.raises(FlexslewError, match=match):
        register_metric(Metric(**base))
    assert len(METRICS) == n
    with pytest.raises(FlexslewError, match="give key, unit"):
        register_metric(key="x_deg")


# ------------------------------------------------------------------ [metrics] table
def test_metrics_table_parses_and_validates():
    spec = parse_metrics_table({"tolerance_deg": 0.01, "window_start_s": 40,
                                "window_end_s": float("inf"), "residual_after_s": 10.0})
    assert dict(spec.params) == {"tolerance_deg": 0.01, "window_start_s": 40.0,
                                 "window_end_s": math.inf, "residual_after_s": 10.0}
    assert set(spec.keys()) == set(METRICS)
    assert parse_metrics_table(None).keys() == METRIC_KEYS + tuple(
        k for k in ("tracking_rms_deg", "tracking_max_deg", "command_error_rms_deg",
                    "command_error_max_deg", "peak_torque_rate_Nm_s"))
    for table, match in [
        ({"tolerance": 0.01}, r"\[metrics\]\.tolerance: unknown.*did you mean 'tolerance_deg'"),
        ({"tolerance_deg": 0}, r"\[metrics\]\.tolerance_deg = 0.0: must be > 0"),
        ({"tolerance_deg": True}, "not a boolean"),
        ({"tolerance_deg": "0.01"}, "must be a number, not a string"),
        ({"window_end_s": "inf"}, "must be a number, not a string"),
        ({"window_start_s": -1}, r"window_start_s = -1.0: must be >= 0"),
        ({"window_start_s": 5, "window_end_s": 4}, "window_end_s = 4.0: must be >= "
                                                   "window_start_s"),
        ({"residual_after_s": float("nan")}, "must be finite"),
        ([1, 2], "must be a table"),
    ]:
        with pytest.raises(ScenarioError, match=match):
            parse_metrics_table(table)


# ------------------------------------------------------------------ real runs
@pytest.fixture(scope="module")
def runs():
    # The paper's plant under two shipped cases, 40 s (the VSOFC + SC + IS case settles inside).
    from flexslew.scenario import load_scenario
    return {name: load_scenario(name).updated({"duration_s": 40.0}).simulate()
            for name in ("vsofc-sc-is", "pid-awc")}


def _bits(a, b):
    return np.float64(a).tobytes() == np.float64(b).tobytes()


@pytest.mark.parametrize("name", ["vsofc-sc-is", "pid-awc"])
def test_kernel_keys_through_the_registry_are_bit_identical(runs, name):
    r = runs[name]
    ref = compute_metrics(r.theta, r.torque, r.energy, r.dt, r.reference.target,
                          r.actuator.limits, r.residual_after)
    plain = r.metrics()
    assert tuple(plain) == METRIC_KEYS and all(_bits(plain[k], ref[k]) for k in METRIC_KEYS)
    via = r.metrics(*METRIC_KEYS)
    assert tuple(via) == METRIC_KEYS and all(_bits(via[k], ref[k]) for k in METRIC_KEYS)
    for k in METRIC_KEYS:
        assert _bits(r.metrics(k)[k], ref[k])
    series = {"theta": r.theta, "torque": r.torque, "energy": r.energy, "dt": r.dt,
              "target": r.reference.target, "limits": r.actuator.limits}
    ev_ = evaluate(METRIC_KEYS, series, {"residual_after_s": r.residual_after})
    assert all(_bits(ev_[k], ref[k]) for k in METRIC_KEYS)


def test_residual_after_moves_the_kernel_window(runs):
    # Truth: residual_energy = max E over t >= residual_after_s, by NumPy on the series.
    r = runs["vsofc-sc-is"]
    for after in (0.0, 12.5, 39.0):
        got = r.metrics(residual_after_s=after)
        assert got["residual_energy"] == r.energy[r.t >= after - 1e-12].max()
        assert _bits(got["settling_time_s"], r.metrics()["settling_time_s"])
    assert math.isnan(r.metrics("residual_energy", residual_after_s=41.0)["residual_energy"])


def test_new_metrics_agree_with_the_kernel_where_they_coincide(runs):
    # Second method: with the hold angle = the target, the manoeuvre's end at 0 and a tolerance
    # of 2 % of the slew, the time to hold is the kernel's settling time (to one sample: the band
    # is compared in deg here, in rad there); the hold RMS from that time is pointing_rms_deg.
    r = runs["vsofc-sc-is"]
    m = r.metrics()
    target_deg = math.degrees(r.reference.target)
    assert math.isfinite(m["settling_time_s"])
    got = r.metrics("hold_entry_time_s", "hold_error_rms_deg", "peak_torque_rate_Nm_s",
                    tolerance_deg=0.02 * abs(target_deg), end_time_s=0.0, hold_deg=target_deg,
                    window_start_s=m["settling_time_s"])
    assert abs(got["hold_entry_time_s"] - m["settling_time_s"]) <= r.dt
    assert got["hold_error_rms_deg"] == pytest.approx(m["pointing_rms_deg"], rel=1e-9)
    # peak torque rate <= the total variation (chattering_index * duration) and >= its mean
    tv = m["chattering_index"] * r.duration
    assert tv / (r.t.size - 1) / r.dt <= got["peak_torque_rate_Nm_s"] <= tv / r.dt


def test_defaults_come_from_the_run_manoeuvre(runs):
    # Truth: a run without a command object is a step to reference.target shaped by its shaper:
    # end = shaper.duration, hold = target (flexslew.command.shaped). (This 40 s run holds
    # within 0.7 deg over its last 5 s: a 1 deg tolerance is held.)
    r = runs["vsofc-sc-is"]
    cmd = shaped(Step(r.reference.target), r.shaper)
    assert cmd.end_time == pytest.approx(r.shaper.duration)
    keys = ("tracking_rms_deg", "command_error_max_deg", "hold_entry_time_s")
    implicit = r.metrics(*keys, tolerance_deg=1.0)
    explicit = r.metrics(*keys, tolerance_deg=1.0, end_time_s=cmd.end_time,
                         hold_deg=math.degrees(r.reference.target))
    via_cmd = r.metrics(*keys, tolerance_deg=1.0, command=cmd)
    assert implicit == explicit == via_cmd
    # independent: tracking RMS over [0, end] by NumPy; the shaped command's error exceeds it
    w = r.t <= cmd.end_time + 1e-12
    assert implicit["tracking_rms_deg"] == pytest.approx(
        math.degrees(np.sqrt(np.mean((r.theta[w] - r.theta_ref[w]) ** 2))), rel=1e-12)
    assert math.isfinite(implicit["hold_entry_time_s"])
    spec = parse_metrics_table({"tolerance_deg": 1.0, "window_start_s": 30.0})
    both = spec.compute(r)
    assert set(both) == set(METRICS)
    assert both["hold_entry_time_s"] == implicit["hold_entry_time_s"]
    assert all(_bits(both[k], r.metrics()[k]) for k in METRIC_KEYS)
    with pytest.raises(SimulationError, match="tolerance_deg"):
        r.metrics("tracking_rms_deg", tolerance_deg=1.0)


# ------------------------------------------------------------------ the page
def test_docs_page_quotes_the_generated_table():
    # Truth: docs/metrics.md holds the output of docs/make_metrics_table.py (a fresh process:
    # only the built-in metrics).
    out = subprocess.run([sys.executable, str(ROOT / "docs" / "make_metrics_table.py")],
                         capture_output=True, text=True, check=True, timeout=120).stdout
    doc = (ROOT / "docs" / "metrics.md").read_text()
    assert_quoted(out, doc, "docs/metrics.md", "docs/make_metrics_table.py")
    assert out.count("\n| `") == len(METRICS)


def test_a_metric_is_callable_on_plain_series():
    # By hand: theta 1 deg until t = 4.9, 0 after: about a 0 deg hold, a 0.5 deg band is held
    # from t = 5.0; p-p over [0, 10] is 1 deg.
    assert METRICS["hold_entry_time_s"]({"t": T1, "theta": TH1}, tolerance_deg=0.5,
                                        end_time_s=0.0, hold_deg=0.0) == pytest.approx(5.0)
    assert METRICS["hold_jitter_pp_deg"]({"t": T1, "theta": TH1},
                                         window_start_s=0.0) == pytest.approx(1.0)


def test_a_user_metric_with_a_parameter_goes_through_the_table_and_the_run(runs):
    # Truth: share of samples with |theta - theta_ref| > threshold, by NumPy on the run's series.
    m = register_metric(Metric(
        key="tracking_out_fraction", unit="1", needs=("theta", "theta_ref"),
        params=(Param("threshold_deg", "deg", "the tracking threshold", minimum=0.0,
                      strict=True),),
        formula="share of samples with |θ − θ_ref| > threshold_deg", window="whole run",
        function=lambda s, p: float(np.mean(np.abs(np.degrees(s["theta"] - s["theta_ref"]))
                                            > p["threshold_deg"]))))
    try:
        r = runs["pid-awc"]
        spec = parse_metrics_table({"threshold_deg": 0.1})
        assert "tracking_out_fraction" in spec.keys()
        want = np.mean(np.abs(np.degrees(r.theta - r.theta_ref)) > 0.1)
        assert spec.compute(r)["tracking_out_fraction"] == want
        assert r.metrics("tracking_out_fraction", threshold_deg=0.1) == {
            "tracking_out_fraction": want}
        with pytest.raises(ScenarioError, match="threshold_deg = -1.0: must be > 0"):
            parse_metrics_table({"threshold_deg": -1})
    finally:
        fm._METRICS.pop(m.key)
    with pytest.raises(ScenarioError, match="unknown metric parameter"):
        parse_metrics_table({"threshold_deg": 0.1})


def test_the_run_manoeuvre_field_sets_the_defaults(runs):
    # Truth: a result carrying its Command takes end time and hold from it, as command= does.
    import dataclasses

    r = runs["pid-awc"]
    cmd = Step(r.reference.target)
    r2 = dataclasses.replace(r, manoeuvre=shaped(cmd, r.shaper) if r.shaper else cmd)
    keys = ("hold_entry_time_s", "tracking_max_deg")
    assert r2.metrics(*keys, tolerance_deg=1.0) == r.metrics(*keys, tolerance_deg=1.0,
                                                              command=r2.manoeuvre)
    r3 = dataclasses.replace(r, manoeuvre=Step(r.reference.target + math.radians(0.5)))
    assert r3.metrics("hold_error_rms_deg", window_start_s=39.0)["hold_error_rms_deg"] == \
        pytest.approx(math.degrees(np.sqrt(np.mean(
            (r.theta[r.t >= 39.0 - 1e-9] - r.reference.target - math.radians(0.5)) ** 2))),
            rel=1e-9)
    with pytest.raises(SimulationError, match="must map series names"):
        evaluate(("hold_jitter_pp_deg",), [T1, TH1], {"window_start_s": 0.0})
