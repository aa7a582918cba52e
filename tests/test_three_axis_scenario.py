"""Three-axis scenario files (src/flexslew/three_axis/scenario.py), run_file, plots, campaign3.

Truths checked: a shipped file builds exactly the objects its keys say (compared with the same
objects built by hand, to the bit); ``resolved_toml()`` reloaded repeats the run bit for bit;
every bad input is a ScenarioError naming the file and the key path (an unknown key with the
nearest valid one); a modal-data path cannot read outside the scenario's directory; a campaign
row depends only on (seed, index); its requirement verdicts equal the metric compared with the
bound; the fuzz (bounded, below): a mutated shipped file is refused with a ScenarioError that
names a key of the file, or loads and runs to finite metrics.
"""

from __future__ import annotations

import math
import re
import shutil
import tomllib
from datetime import timedelta

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from flexslew import VSOFC, zvd
from flexslew.errors import CampaignError, ScenarioError, SimulationError
from flexslew.three_axis import (METRIC_KEYS3, EigenAxisSlew, FlexibleSpacecraft3, VSOFC3,
                                 WheelCluster, simulate3)
from flexslew.three_axis import scenario as s3
from flexslew.three_axis.campaign import Dispersions3, campaign3, sample3

SHIPPED = s3.scenario3_names()
SHORT = 4.0          # s: the tests fly short pieces of the shipped slews

BASE = """kind = "three-axis"
dt_s = 0.01
duration_s = 3.0
seed = 7
residual_after_s = 1.0

[plant]
J = [[42.0, 0.8, -0.5], [0.8, 28.0, 0.3], [-0.5, 0.3, 36.0]]
participation = [[0.0, 0.0, 2.83], [1.9, 0.0, 0.0]]
frequencies = [3.161, 2.4]
damping = 0.004

[wheels]
preset = "pyramid"
spin_inertia_kgm2 = 0.05
torque_limit_Nm = 0.3
momentum_limit_Nms = 4.0

[slew]
axis = [1.0, 1.0, 1.0]
angle_deg = 60.0
shaper = ["zvd:3.161:0.004"]

[controller]
type = "vsofc3"
switching = "tanh"
compensator = true

[disturbance]
kind = "gaussian"
amplitude_Nm = 0.01
hold_s = 0.1
"""


def _write(tmp_path, text, name="case.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _err(text_or_path, tmp_path=None):
    path = text_or_path if tmp_path is None else _write(tmp_path, text_or_path)
    with pytest.raises(ScenarioError) as ei:
        s3.load(path)
    return str(ei.value)


# --- the shipped case --------------------------------------------------------------------
def test_shipped_names_and_recognition():
    # four cases of the issue: {PID + AWC, VSOFC + SC tanh} x {unshaped, ZVD x ZVD}, and the
    # S-curve command case (tests/test_three_axis_command.py)
    assert set(SHIPPED) == {"skew60-pid-awc", "skew60-pid-awc-zvd", "skew60-vsofc-sc-tanh",
                            "skew60-vsofc-sc-tanh-zvd", "skew60-vsofc-sc-scurve"}
    for n in SHIPPED:
        assert s3.is_three_axis(n)
        assert s3.is_three_axis(s3.scenario3_path(n))
    assert not s3.is_three_axis("vsofc-sc-is")          # a single-axis name is not
    from flexslew.scenario import scenario_path
    assert not s3.is_three_axis(str(scenario_path("vsofc-sc-is")))


def test_shipped_file_builds_the_hand_built_objects():
    # truth: the same objects built by hand from the documented values, compared exactly
    run = s3.load("skew60-vsofc-sc-tanh-zvd")
    J = [[42.0, 0.8, -0.5], [0.8, 28.0, 0.3], [-0.5, 0.3, 36.0]]
    D = [[0, 0, 2.83], [1.9, 0, 0], [0, 0, 0.45], [0.35, 0, 0]]
    plant = FlexibleSpacecraft3(J, D, [3.161, 2.4, 16.954, 14.0], 0.004)
    for a in ("J", "participation", "frequencies", "damping"):
        np.testing.assert_array_equal(getattr(run.plant, a), getattr(plant, a))
    wheels = WheelCluster.pyramid(spin_inertia=0.05, torque_limit=0.3, momentum_limit=4.0)
    np.testing.assert_array_equal(run.actuator.axes, wheels.axes)
    slew = EigenAxisSlew.degrees([1, 1, 1], 60.0,
                                 shaper=zvd(3.161, 0.004).convolve(zvd(2.4, 0.004)))
    ctl = VSOFC3(VSOFC(switching="tanh", compensator=True))
    assert run.controller == ctl
    a = run.replace(duration=SHORT).simulate()
    b = simulate3(plant, ctl, slew, actuator=wheels, duration=SHORT, dt=run.dt)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.wheel_momentum, b.wheel_momentum)


@pytest.mark.parametrize("name", SHIPPED)
def test_resolved_toml_repeats_the_run_exactly(name, tmp_path):
    run = s3.load(name).replace(duration=SHORT, residual_after=1.0)
    text = run.resolved_toml()
    data = tomllib.loads(text)
    assert "modal_data" not in data["plant"]            # inlined: the file stands alone
    data["duration_s"], data["residual_after_s"] = SHORT, 1.0
    again = s3.from_dict(data, source="resolved")
    r1, r2 = run.simulate(), again.simulate()
    for k in ("q", "omega", "eta", "eta_rate", "wheel_momentum", "torque"):
        np.testing.assert_array_equal(getattr(r1, k), getattr(r2, k))
    assert run.metrics(r1) == again.metrics(r2) or all(
        (a == b) or (math.isnan(a) and math.isnan(b))
        for a, b in zip(run.metrics(r1).values(), again.metrics(r2).values()))
    # and the resolved text itself reloads from a file to the same resolved text
    p = _write(tmp_path, text)
    assert s3.load(p).resolved_toml().split("\n", 2)[2] == text.split("\n", 2)[2]


def test_resolved_with_a_seeded_disturbance(tmp_path):
    run = s3.load(_write(tmp_path, BASE))
    p2 = _write(tmp_path, run.resolved_toml(), "again.toml")
    r1, r2 = run.simulate(), s3.load(p2).simulate()
    np.testing.assert_array_equal(r1.q, r2.q)
    # the gaussian draws come from the recorded seed: another seed, another run
    r3 = run.replace(seed=8).simulate()
    assert not np.array_equal(r1.q, r3.q)
    d = run.disturbance.series(300, 0.01, 7)
    assert d.shape == (301, 3) and np.all(d[:10] == d[0])          # held 0.1 s = 10 samples
    assert abs(float(np.std(run.disturbance.series(100000, 0.01, 1))) - 0.01) < 1e-3


def test_run_file_writes_metrics_scenario_and_figure(tmp_path):
    src = _write(tmp_path, BASE.replace("duration_s = 3.0", "duration_s = 2.0"))
    out = tmp_path / "out"
    m = s3.run_file(src, out=out)
    assert m["scenario"] == "case"
    assert set(m) == {"scenario", *METRIC_KEYS3}
    import json
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["peak_wheel_torque_Nm"] == pytest.approx(m["peak_wheel_torque_Nm"], rel=1e-15)
    assert saved["settling_time_s"] is None or math.isfinite(saved["settling_time_s"])
    assert (out / "three_axis.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = s3.load(out / "scenario.toml")
    np.testing.assert_array_equal(again.simulate().q, s3.load(src).simulate().q)


# --- errors --------------------------------------------------------------------------------
@pytest.mark.parametrize("edit, key", [
    (("[wheels]", "[wheels]\ntorque_limt_Nm = 0.3"), "wheels.torque_limt_Nm"),
    (("kind = \"three-axis\"", "kind = \"three-axis\"\ndt = 0.01"), "dt"),
    (("[controller]", "[controller]\nlamda = 0.5"), "controller.lamda"),
    (("angle_deg = 60.0", "angle_deg = 60.0\n[slew.reference]\nbandwith = 1.0"),
     "slew.reference.bandwith"),
])
def test_unknown_key_named_with_the_nearest(tmp_path, edit, key):
    msg = _err(BASE.replace(*edit), tmp_path)
    assert f"case.toml: {key}: unknown key" in msg
    assert "did you mean" in msg


@pytest.mark.parametrize("edit, key", [
    (("angle_deg = 60.0", "angle_deg = 0.0"), "slew.angle_deg"),
    (("angle_deg = 60.0", "angle_deg = 200.0"), "slew.angle_deg"),
    (("axis = [1.0, 1.0, 1.0]", "axis = [0.0, 0.0, 0.0]"), "slew.axis"),
    (("axis = [1.0, 1.0, 1.0]", "axis = [1.0, 1.0]"), "slew.axis"),
    (("frequencies = [3.161, 2.4]", "frequencies = [3.161, -2.4]"), "plant.frequencies[1]"),
    (("frequencies = [3.161, 2.4]", "frequencies = [3.161]"), "plant.frequencies"),
    (("damping = 0.004", "damping = 1.5"), "plant.damping"),
    (("[0.8, 28.0, 0.3]", "[0.9, 28.0, 0.3]"), "plant.J"),
    (("[1.9, 0.0, 0.0]]", "[9.0, 0.0, 0.0]]"), "plant.participation"),
    (("[1.9, 0.0, 0.0]]", "[1.9, 0.0]]"), "plant.participation"),
    (("torque_limit_Nm = 0.3", "torque_limit_Nm = -0.3"), "wheels.torque_limit_Nm"),
    (("torque_limit_Nm = 0.3", "torque_limit_Nm = [0.3, 0.3]"), "wheels.torque_limit_Nm"),
    (("torque_limit_Nm = 0.3", "torque_limit_Nm = true"), "wheels.torque_limit_Nm"),
    (("preset = \"pyramid\"", "preset = \"custom\""), "wheels.G"),
    (("preset = \"pyramid\"", "preset = \"orthogonal\"\ncant_deg = 30.0"), "wheels.cant_deg"),
    (("spin_inertia_kgm2 = 0.05", "spin_inertia_kgm2 = 50.0"), "wheels.spin_inertia_kgm2"),
    (("spin_inertia_kgm2 = 0.05", "spin_inertia_kgm2 = 1e-300"), "wheels.spin_inertia_kgm2"),
    (("duration_s = 3.0", "duration_s = 3.005"), "duration_s"),
    (("duration_s = 3.0", "duration_s = 1e9"), "duration_s"),
    (("residual_after_s = 1.0", "residual_after_s = 10.0"), "residual_after_s"),
    (("type = \"vsofc3\"", "type = \"vsofc\""), "controller.type"),
    (("switching = \"tanh\"", "switching = \"tan\""), "controller.switching"),
    (("shaper = [\"zvd:3.161:0.004\"]", "shaper = [\"zvq:3.161\"]"), "slew.shaper[0]"),
    (("shaper = [\"zvd:3.161:0.004\"]", "shaper = []"), "slew.shaper"),
    (("hold_s = 0.1", "hold_s = 0.001"), "disturbance.hold_s"),
    (("kind = \"gaussian\"", "kind = \"none\""), "disturbance.amplitude_Nm"),
    (("amplitude_Nm = 0.01", "amplitude_Nm = nan"), "disturbance.amplitude_Nm"),
    (("seed = 7", "seed = -1"), "seed"),
    (("seed = 7", "seed = 99999999999999999999"), "seed"),
    (("[wheels]", "[body_torque]\nlimit_Nm = 0.5\n\n[wheels]"), "wheels"),
])
def test_bad_value_named_by_key(tmp_path, edit, key):
    assert edit[0] in BASE
    msg = _err(BASE.replace(*edit), tmp_path)
    assert msg.startswith(f"{tmp_path / 'case.toml'}: {key}"), msg


def test_not_three_axis_and_not_toml(tmp_path):
    assert "kind" in _err(BASE.replace('kind = "three-axis"\n', ""), tmp_path)
    assert "not valid TOML" in _err("kind = \n", tmp_path)
    p = tmp_path / "bad.toml"
    p.write_bytes(b'kind = "three-axis"\n\xff')
    assert "not UTF-8" in _err(p)
    assert "no such" in _err(tmp_path / "missing.toml")
    with pytest.raises(ScenarioError, match="did you mean 'skew60-pid-awc'"):
        s3.load("skew60-pid-aw")


# --- modal data confined to the scenario's directory ------------------------------------
def _modal_base(rel):
    return BASE.replace("participation = [[0.0, 0.0, 2.83], [1.9, 0.0, 0.0]]\n"
                        "frequencies = [3.161, 2.4]\ndamping = 0.004\n",
                        f'modal_data = "{rel}"\n')


CSV = "frequency_rad_s,damping,delta_x,delta_y,delta_z\n3.161,0.004,0,0,2.83\n"


def test_modal_data_relative_file(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "m.csv").write_text(CSV)
    run = s3.load(_write(tmp_path, _modal_base("sub/m.csv")))
    np.testing.assert_array_equal(run.plant.participation, [[0, 0, 2.83]])
    # found relative to the scenario, not to the working directory
    assert run.plant.frequencies.tolist() == [3.161]


@pytest.mark.parametrize("rel, why", [
    ("/etc/passwd.csv", "no absolute path"), ("../m.csv", "no '..'"),
    ("sub/../../m.csv", "no '..'"), ("link.csv", "outside"), ("m.txt", ".csv or .toml"),
    ("nothere.csv", "cannot be read"), ("~/m.csv", "no absolute path"),
    ("dir.csv", "not a regular file")])
def test_modal_data_cannot_leave_the_directory(tmp_path, rel, why):
    inner = tmp_path / "case"
    inner.mkdir()
    (tmp_path / "m.csv").write_text(CSV)
    (inner / "link.csv").symlink_to(tmp_path / "m.csv")
    (inner / "dir.csv").mkdir()
    msg = _err(_write(inner, _modal_base(rel)))
    assert "plant.modal_data" in msg and why in msg, msg


def test_modal_data_with_inline_data_refused(tmp_path):
    (tmp_path / "m.csv").write_text(CSV)
    text = _modal_base("m.csv").replace('modal_data = "m.csv"', 'modal_data = "m.csv"\n'
                                        'frequencies = [1.0]')
    assert "plant.frequencies: is given but plant.modal_data" in _err(text, tmp_path)
    with pytest.raises(ScenarioError, match="plant.modal_data"):
        s3.from_dict(tomllib.loads(_modal_base("m.csv")))       # no file: nothing to be relative to


# --- engine extensions used by the campaign ---------------------------------------------
def test_allocation_axes_and_nominal_design():
    run = s3.load("skew60-vsofc-sc-tanh").replace(duration=2.0)
    w = run.actuator
    # allocation on the true axes by default; given nominal axes, G_a^+ is theirs
    tilted = WheelCluster(w.axes + 0.01 * np.eye(3, 4), spin_inertia=0.05, torque_limit=0.3,
                          allocation_axes=w.axes)
    np.testing.assert_allclose(tilted.pinv, np.linalg.pinv(w.axes), rtol=0, atol=1e-15)
    with pytest.raises(SimulationError, match="allocation_axes"):
        WheelCluster(w.axes, allocation_axes=np.eye(3))
    # nominal = plant is the default: identical runs
    a = run.simulate()
    b = run.simulate(nominal=run.plant)
    np.testing.assert_array_equal(a.q, b.q)


# --- campaign -----------------------------------------------------------------------------
DISP = Dispersions3(inertia=0.1, frequency=0.1, participation=0.1, wheel_torque=0.2,
                    wheel_momentum=0.2, misalignment_rad=0.01)


def _same_rows(a, b):
    assert a.column_names == b.column_names
    for k in a.column_names:
        x, y = a.column(k).to_pylist(), b.column(k).to_pylist()
        if k == "error":
            assert x == y
        else:                                            # NaN == NaN here (never settled)
            np.testing.assert_array_equal(np.array(x, float), np.array(y, float), err_msg=k)


def test_campaign_rows_depend_only_on_seed_and_index(tmp_path):
    run = s3.load("skew60-vsofc-sc-tanh").replace(duration=2.0, residual_after=1.0)
    req = {"peak_wheel_torque_Nm": 0.29, "final_pointing_error_rad": 1.0}
    t6 = campaign3(run, samples=6, seed=11, dispersions=DISP, requirements=req, workers=2,
                   out=tmp_path)
    t3 = campaign3(run, samples=3, seed=11, dispersions=DISP, requirements=req, workers=1)
    _same_rows(t3, t6.slice(0, 3))
    assert t6.column("seed").to_pylist() == [11] * 6
    assert t6.schema.metadata[b"flexslew.seed"] == b"11"
    other = campaign3(run, samples=3, seed=12, dispersions=DISP)
    assert other.column("J_scale_x").to_pylist() != t3.column("J_scale_x").to_pylist()
    # the verdicts are the metric compared with the bound
    tw = np.array(t6.column("peak_wheel_torque_Nm").to_pylist())
    assert t6.column("req_peak_wheel_torque_Nm").to_pylist() == (tw <= 0.29).tolist()
    assert t6.column("pass").to_pylist() == (tw <= 0.29).tolist()
    import pyarrow.parquet as pq
    _same_rows(pq.read_table(tmp_path / "campaign3.parquet"), t6)
    # a sample is what sample3 draws: the row's scales rebuild its plant
    plant, act, draws = sample3(run, DISP, 11, 4)
    assert draws["frequency_scale_2"] == t6.column("frequency_scale_2")[4].as_py()
    np.testing.assert_allclose(plant.frequencies[1], run.plant.frequencies[1]
                               * draws["frequency_scale_2"], rtol=1e-15)
    assert 0 < draws["misalignment_rad_1"] < 0.1
    assert np.allclose(np.linalg.norm(act.axes, axis=0), 1.0)
    np.testing.assert_allclose(act.pinv, run.actuator.pinv, rtol=0, atol=0)   # nominal G^+
    assert all(0.9 - 1e-12 <= v <= 1.1 + 1e-12 for k, v in draws.items()
               if k.startswith(("J_scale", "frequency_scale")))


def test_campaign_refuses_bad_input():
    run = s3.load("skew60-pid-awc").replace(duration=2.0, residual_after=1.0)
    with pytest.raises(CampaignError, match="requirements: unknown metric 'settling_time'"):
        campaign3(run, samples=2, seed=1, requirements={"settling_time": 1.0})
    with pytest.raises(CampaignError, match="inertia = 2.0"):
        Dispersions3(inertia=2.0)
    with pytest.raises(CampaignError, match="misalignment_rad"):
        Dispersions3(misalignment_rad=5.0)
    with pytest.raises(CampaignError, match="samples"):
        campaign3(run, samples=0, seed=1)


# --- fuzz ---------------------------------------------------------------------------------
def _paths(d, prefix=()):
    for k, v in d.items():
        yield prefix + (k,)
        if isinstance(v, dict):
            yield from _paths(v, prefix + (k,))


_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-2**70, 2**70),
    st.sampled_from([0, 1, -1, 0.0, -0.0, 1e-300, 1e300, 1e100, 0.5, 2.0, 1e9]),
    st.booleans(), st.text(max_size=12), st.sampled_from(["none", "pyramid", "x", "pid3",
                                                          "vsofc3", "tanh", "../m.csv"]),
    st.lists(st.floats(-10, 10), max_size=5),
    st.lists(st.lists(st.floats(-50, 50), min_size=3, max_size=3), max_size=4),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2))

FUZZ = settings(max_examples=int(__import__("os").environ.get("FLEXSLEW_FUZZ3", 200)), deadline=timedelta(seconds=20),
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _numeric(v):
    if isinstance(v, list):
        return bool(v) and all(_numeric(x) for x in v)
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _scaled(v, f):
    if isinstance(v, list):
        return [_scaled(x, f) for x in v]
    return type(v)(v * f) if isinstance(v, float) else int(v * f)


def _key_named(msg, data):
    """The message names the file and a key path that exists in (or was added to) the data."""
    m = re.match(r"^fuzz\.toml: ([A-Za-z_][\w.]*(?:\[\d+\])*)", msg)
    if not m:
        return False
    head = m.group(1).split("[")[0].split(".")
    return head[0] in data or head[0] in s3.Scenario3.model_fields


@FUZZ
@given(name=st.sampled_from(SHIPPED), data=st.data())
def test_fuzz_mutated_shipped_files(name, data, tmp_path_factory):
    d = tmp_path_factory.mktemp("fz")
    shutil.copy(s3.scenario3_path(name).parent / "two-arrays.csv", d / "two-arrays.csv")
    doc = tomllib.loads(s3.scenario3_path(name).read_text())
    if data.draw(st.booleans()):                         # the resolved form: every key present
        doc = tomllib.loads(s3.load(name).resolved_toml())
    paths = list(_paths(doc))
    for _ in range(data.draw(st.integers(1, 2))):
        path = data.draw(st.sampled_from(paths))
        parent = doc
        for k in path[:-1]:
            parent = parent[k] if isinstance(parent.get(k), dict) else {}
        op = data.draw(st.sampled_from(["set", "set", "scale", "scale", "delete", "add"]))
        old = parent.get(path[-1])
        if op == "scale" and _numeric(old):              # a plausible value: mostly loads, runs
            f = data.draw(st.sampled_from([0.0, 0.5, 0.9, 1.1, 2.0, 10.0, -1.0]))
            parent[path[-1]] = _scaled(old, f)
        elif op in ("set", "scale"):
            parent[path[-1]] = data.draw(_VALUES)
        elif op == "delete":
            parent.pop(path[-1], None)
        else:
            parent[data.draw(st.text("abcdefghij_", min_size=1, max_size=8))] = 1.0
    from flexslew.scenario import dumps_toml
    try:
        text = dumps_toml(doc)
    except (TypeError, ValueError):
        event("not writable as TOML")
        return                                           # nothing to load
    p = d / "fuzz.toml"
    p.write_text(text)
    try:
        run = s3.load(p)
    except ScenarioError as exc:
        msg = str(exc).replace(str(p), "fuzz.toml")
        assert _key_named(msg, doc), msg
        event("refused")
        return
    steps = min(int(round(run.duration / run.dt)), 200)
    run = run.replace(duration=steps * run.dt, residual_after=0.0)
    try:
        m = run.metrics()
    except SimulationError as exc:                       # a legitimate run outcome only
        assert "diverged" in str(exc), str(exc)
        event("diverged")
        return
    for k in ("final_pointing_error_rad", "peak_pointing_error_rad", "peak_energy",
              "saturation_fraction", "peak_body_torque_Nm", "residual_energy"):
        assert math.isfinite(m[k]), (k, m)
    event("ran")


def test_other_actuators_and_the_overlay_figure(tmp_path):
    # body torque, orthogonal and custom wheel sets build what they say
    body = BASE.replace("""[wheels]
preset = "pyramid"
spin_inertia_kgm2 = 0.05
torque_limit_Nm = 0.3
momentum_limit_Nms = 4.0""", """[body_torque]
limit_Nm = [0.5, 0.4, 0.3]
allocation = "clip\"""")
    run = s3.load(_write(tmp_path, body, "body.toml"))
    assert run.actuator.n_wheels == 0 and run.actuator.limit.tolist() == [0.5, 0.4, 0.3]
    r = run.simulate()
    assert np.all(np.abs(r.torque) <= np.array([0.5, 0.4, 0.3]) + 1e-15)
    ortho = s3.load(_write(tmp_path, BASE.replace('preset = "pyramid"', 'preset = "orthogonal"'),
                           "o.toml"))
    np.testing.assert_array_equal(ortho.actuator.axes, np.eye(3))
    G = "[[1.0, 0.0, 0.0, 0.6], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.8]]"
    custom = s3.load(_write(tmp_path, BASE.replace('preset = "pyramid"',
                                                   f'preset = "custom"\nG = {G}'), "c.toml"))
    np.testing.assert_allclose(custom.actuator.axes[:, 3], [0.6, 0.0, 0.8], rtol=1e-15)
    p = _write(tmp_path, custom.resolved_toml(), "c2.toml")
    np.testing.assert_array_equal(s3.load(p).simulate().q, custom.simulate().q)
    from flexslew.three_axis.plots import plot3, plot3_overlay
    fig = plot3_overlay({"a": r, "b": custom.simulate()})
    assert len(fig.axes) == 2 and len(fig.axes[0].lines) == 2
    fig = plot3(r)                                       # no wheels: the wheel panels say so
    assert len(fig.axes) == 6 and "no wheels" in fig.axes[4].texts[0].get_text()


def test_campaign_gaussian_disturbance_per_sample(tmp_path):
    # truth: sample i's disturbance is Disturbance3.series from SeedSequence([seed, i, 1]);
    # replaying sample 1 alone with that series gives its row's metrics exactly
    run = s3.load(_write(tmp_path, BASE)).replace(duration=2.0)
    tab = campaign3(run, samples=2, seed=5, dispersions=DISP)
    plant, act, _ = sample3(run, DISP, 5, 1)
    d = run.disturbance.series(200, run.dt, np.random.SeedSequence([5, 1, 1]))
    r = simulate3(plant, run.controller, run.slew, actuator=act, duration=2.0, dt=run.dt,
                  disturbance=d, nominal=run.plant)
    m = r.metrics(tolerance=run.tolerance, residual_after=run.residual_after)
    for k in ("final_pointing_error_rad", "peak_energy", "peak_wheel_momentum_Nms"):
        assert tab.column(k)[1].as_py() == m[k], k
    assert tab.column("peak_energy")[0].as_py() != tab.column("peak_energy")[1].as_py()


def test_wheel_spin_inertia_too_large_with_a_command_names_the_key(tmp_path):
    # found by the fuzz above: with a [command], the command was sized on J_w before the wheels'
    # check ran, and a too-large spin inertia gave the plant's "J = -0.27: must be > 0" instead
    # of the key to fix
    name = "skew60-vsofc-sc-scurve"
    shutil.copy(s3.scenario3_path(name).parent / "two-arrays.csv", tmp_path / "two-arrays.csv")
    doc = tomllib.loads(s3.scenario3_path(name).read_text())
    assert "command" in doc
    doc["wheels"]["spin_inertia_kgm2"] = 100.0
    from flexslew.scenario import dumps_toml
    p = tmp_path / "big-wheels.toml"
    p.write_text(dumps_toml(doc))
    with pytest.raises(ScenarioError, match=r"wheels\.spin_inertia_kgm2"):
        s3.load(p)


def test_control_characters_are_refused(tmp_path):
    # the three-axis reader applies the single-axis rule (tests/test_scenario.py)
    msg = _err(BASE.replace('kind = "three-axis"', 'kind = "three-axis"\ndescription = '
                            '"a\\u001b]0;title\\u0007b"'), tmp_path)
    assert "description" in msg and "control character U+001B" in msg and "\x1b" not in msg
