"""Scenario files: schema, loader, resolved TOML, errors (src/flexslew/scenario.py)."""

from __future__ import annotations

import math
import re
import tomllib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexslew import VSOFC, PIDAntiWindup, ScenarioError
from flexslew.metrics import METRIC_KEYS
from flexslew.scenario import (PAPER_CASES, RunSpec, Scenario, dumps_toml, list_scenarios,
                               load_scenario, scenario_names, shipped_text)
from flexslew.shaping import paper_shaper

MINIMAL = '[controller]\ntype = "vsofc"\n'


def write(tmp_path, text, name="case.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


# --------------------------------------------------------------------------------------------
# The shipped cases
# --------------------------------------------------------------------------------------------
def test_the_seven_cases_ship_in_figure_order():
    # truth: the list of cases, one file each
    assert scenario_names()[:7] == list(PAPER_CASES)
    listing = dict(list_scenarios())
    assert set(PAPER_CASES) <= set(listing)
    assert all(listing[n] and "\n" not in listing[n] for n in PAPER_CASES)


@pytest.mark.parametrize("name", PAPER_CASES)
def test_shipped_case_validates_and_runs(name):
    # truth: a short run of every case gives every metric key, with finite energies
    sc = load_scenario(name)
    assert sc.name == name
    spec = sc.build()
    assert isinstance(spec, RunSpec) and spec.name == name
    r = sc.updated({"duration_s": 3.0}).simulate()
    m = r.metrics()
    assert tuple(m) == METRIC_KEYS
    assert math.isfinite(m["peak_energy"]) and m["peak_energy"] > 0


@pytest.mark.parametrize("name", PAPER_CASES)
def test_shipped_cases_state_no_gains(name):
    # truth: the paper shares one set of gains across its cases; a file states only the
    # structure, so the gains are the dataclass defaults
    data = tomllib.loads(shipped_text(name))
    assert set(data["controller"]) <= {"type", "compensator", "switching"}
    text = shipped_text(name)
    assert "Fig." in text.split("description")[0] or "Eqs. 45-46" in text
    assert "Switching law" in text
    c = load_scenario(name).build().controller
    default = PIDAntiWindup() if data["controller"]["type"] == "pid" else \
        VSOFC(compensator=c.compensator, switching=c.switching)
    assert c == default


def test_case_structure_matches_the_paper():
    # truth: SPEC Sec. 6 table (which case has the compensator, the shaper, tanh)
    specs = {n: load_scenario(n).build() for n in PAPER_CASES}
    for n, s in specs.items():
        assert (s.shaper is not None) == n.endswith(("-is", "-is-tanh"))
        assert s.disturbance.kind == "gaussian" and s.disturbance.amplitude == 0.1
        assert s.uncertainty.input_gain_amplitude == 0.5
        assert s.uncertainty.input_gain_frequency == 4.0
        assert s.actuator.limits == (-0.5, 0.5)
        assert math.isclose(s.reference.target, math.radians(60.0))
    assert isinstance(specs["pid-awc"].controller, PIDAntiWindup)
    assert specs["vsofc-sc"].controller.compensator and not specs["vsofc"].controller.compensator
    assert specs["vsofc-sc-is-tanh"].controller.switching == "tanh"
    assert specs["vsofc-sc-is"].controller.switching == "sign"


def test_design_modes_is_the_papers_shaper():
    # truth: ZVDD on 3.161 rad/s * ZV on 16.954 rad/s, zeta 0.004 (SPEC Sec. 2)
    sc = load_scenario("vsofc-sc-is")
    assert sc.build().shaper == paper_shaper()
    assert sc.shaper_specs == ["zvdd:3.161:0.004", "zv:16.954:0.004"]


def test_explicit_shaper_strings_equal_design_modes(tmp_path):
    p = write(tmp_path, MINIMAL + '[shaper]\nmodes = ["zvdd:3.161:0.004", "zv:16.954:0.004"]\n')
    assert load_scenario(p).build().shaper == paper_shaper()


# --------------------------------------------------------------------------------------------
# Resolved TOML
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", PAPER_CASES)
def test_resolved_toml_round_trips(name, tmp_path):
    # truth: the resolved file, read back, is the same scenario and builds the same objects
    sc = load_scenario(name)
    text = sc.resolved_toml()
    p = write(tmp_path, text, f"{name}.toml")
    again = load_scenario(p)
    # the resolved file fills in the unset counts (reference.n_modes, plant.n_modes)
    plant = sc.model_dump()["plant"] | {"n_modes": sc.build().plant.n_modes}
    assert again.model_dump() == sc.model_dump() | {"reference": again.model_dump()["reference"],
                                                    "plant": plant}
    a, b = sc.build(), again.build()
    for f in ("controller", "reference", "actuator", "disturbance", "uncertainty", "sensors",
              "duration", "dt", "seed"):
        assert getattr(a, f) == getattr(b, f), f
    assert a.shaper == b.shaper
    assert np.array_equal(a.plant.K_qq, b.plant.K_qq) and a.plant.J == b.plant.J
    # every schema key is written (except the unset optional ones)
    data = tomllib.loads(text)
    assert set(data["controller"]) == set(type(sc.controller).model_fields)
    assert "hold_s" not in data["disturbance"] and "# Unset optional keys" in text


def test_resolved_run_is_identical(tmp_path):
    # truth: the same inputs give the same arithmetic (bit-for-bit equal series)
    sc = load_scenario("vsofc-sc-is-tanh").updated({"duration_s": 4.0})
    again = load_scenario(write(tmp_path, sc.resolved_toml()))
    assert sc.simulate() == again.simulate()


def test_campaign_table_passes_through(tmp_path):
    text = MINIMAL + ('[campaign]\nsamples = 64\nseed = 7\n[campaign.dispersions]\n'
                      'frequency_scale = "uniform:0.6:1.4"\n[[campaign.requirements]]\n'
                      'metric = "final_error_deg"\nmax = 0.1\n')
    sc = load_scenario(write(tmp_path, text))
    want = {"samples": 64, "seed": 7, "dispersions": {"frequency_scale": "uniform:0.6:1.4"},
            "requirements": [{"metric": "final_error_deg", "max": 0.1}]}
    assert sc.campaign == want
    assert tomllib.loads(sc.resolved_toml())["campaign"] == want


def test_no_campaign_is_none():
    assert load_scenario("pid-awc").campaign is None


_keys = st.from_regex(r"[a-z][a-z0-9_]{0,8}", fullmatch=True)
_scalars = (st.integers(-10**6, 10**6) | st.booleans()
            | st.floats(allow_nan=False, width=64) | st.text(max_size=12))
_values = st.recursive(_scalars | st.lists(_scalars, max_size=4),
                       lambda inner: st.dictionaries(_keys, inner, max_size=4), max_leaves=12)


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(_keys, _values, max_size=5))
def test_toml_writer_round_trips(data):
    # truth: tomllib (a second, independent implementation) reads back what we wrote
    assert tomllib.loads(dumps_toml(data)) == data


def test_updated_revalidates():
    sc = load_scenario("vsofc")
    v = sc.updated({"reference": {"rigid": True}, "seed": 3})
    assert v.build().reference.rigid and v.seed == 3 and not sc.build().reference.rigid
    with pytest.raises(ScenarioError, match=r"reference\.rigid"):
        sc.updated({"reference": {"rigid": "yes"}})


# --------------------------------------------------------------------------------------------
# Plants
# --------------------------------------------------------------------------------------------
def test_explicit_plant(tmp_path):
    p = write(tmp_path, MINIMAL + '[plant]\nmodel = "explicit"\nn_modes = 2\nJ = 30.0\n'
              'coupling = [2.8, 0.45]\nfrequencies = [3.0, 17.0]\ndamping = [0.01, 0.02]\n')
    plant = load_scenario(p).build().plant
    assert plant.J == 30.0 and np.allclose(plant.frequencies, [3.0, 17.0])
    assert np.allclose(plant.damping, [0.01, 0.02])


def test_appendage_plant(tmp_path):
    # truth: the SPEC Sec. 1 derivation, J ~ 30.0 kg m^2 and a first cantilever mode ~ 2.705
    p = write(tmp_path, MINIMAL + '[plant]\nmodel = "appendage"\n[shaper]\nmodes = "design modes"\n')
    sc = load_scenario(p)
    plant = sc.build().plant
    assert plant.n_modes == 5 and abs(plant.J - 29.986) < 0.01
    assert abs(plant.frequencies[0] - 2.705) < 0.01
    assert sc.shaper_specs[0].startswith("zvdd:2.70")


# --------------------------------------------------------------------------------------------
# Errors: the file, the key path, the reason
# --------------------------------------------------------------------------------------------
BAD = [
    ("unknown-key", '[controller]\ntype = "vsofc"\nlamda = 0.5\n',
     r"controller\.lamda: unknown key; did you mean 'lam'\?"),
    ("unknown-top", 'duraton_s = 30.0\n' + MINIMAL,
     r"duraton_s: unknown key; did you mean 'duration_s'\?"),
    ("keys-after-a-table-belong-to-it", MINIMAL + 'duration_s = 30.0\n',
     r"controller\.duration_s: unknown key"),
    ("unknown-section", MINIMAL + '[refrence]\nrigid = true\n',
     r"refrence: unknown key; did you mean 'reference'\?"),
    ("unknown-pid-key", '[controller]\ntype = "pid"\nkpp = 1.0\n',
     r"controller\.kpp: unknown key; did you mean 'kp'\?"),
    ("wrong-type", MINIMAL + '[actuator]\ntorque_limit_Nm = "half"\n',
     r"actuator\.torque_limit_Nm = \"half\": wrong type"),
    ("wrong-type-bool", '[controller]\ntype = "vsofc"\ncompensator = 1\n',
     r"controller\.compensator = 1: wrong type"),
    ("wrong-type-int", MINIMAL + '[plant]\nn_modes = 2.5\n', r"plant\.n_modes = 2\.5"),
    ("out-of-range", '[controller]\ntype = "vsofc"\ndelta_B = 1.0\n',
     r"controller\.delta_B = 1\.0: input should be less than 1"),
    ("out-of-range-negative", MINIMAL + '[actuator]\ntorque_limit_Nm = -0.5\n',
     r"actuator\.torque_limit_Nm = -0\.5: input should be greater than 0"),
    ("out-of-range-dt", 'dt_s = 0.0\n' + MINIMAL, r"dt_s = 0\.0: input should be greater than 0"),
    ("bad-shaper", MINIMAL + '[shaper]\nmodes = ["zvdd:3.161:0.004", "zq:16.954:0.004"]\n',
     r"shaper\.modes\[1\]: .*unknown type 'zq'"),
    ("bad-shaper-omega", MINIMAL + '[shaper]\nmodes = ["zvdd:fast"]\n', r"shaper\.modes\[0\]: "),
    ("bad-shaper-keyword", MINIMAL + '[shaper]\nmodes = "design mode"\n',
     r"shaper\.modes = \"design mode\": did you mean 'design modes'\?"),
    ("bad-list-item", MINIMAL + '[plant]\nmodel = "explicit"\nn_modes = 2\nJ = 30.0\n'
     'coupling = [2.8, "x"]\nfrequencies = [3.0, 17.0]\n', r"plant\.coupling\[1\]"),
    ("no-controller", 'dt_s = 0.001\n', r"controller: missing"),
    ("bad-controller-type", '[controller]\ntype = "lqr"\n',
     r"controller\.type = \"lqr\": not a registered controller \(registered: .*pid.*vsofc"),
    ("too-many-modes", MINIMAL + '[nominal]\ndesign_modes = 7\n[plant]\nn_modes = 5\n',
     r"nominal\.design_modes"),
    ("explicit-needs-J", MINIMAL + '[plant]\nmodel = "explicit"\ncoupling = [1.0]\n',
     r"plant: J is required"),
    ("paper-with-J", MINIMAL + '[plant]\nJ = 20.0\n', r"plant: J is given"),
    ("duration-not-multiple", 'dt_s = 0.003\nduration_s = 1.0\n' + MINIMAL,
     r"duration_s: .*not a multiple"),
    ("not-toml", '[controller\ntype = "pid"\n', r"not valid TOML"),
]


@pytest.mark.parametrize("case, text, pattern", BAD, ids=[b[0] for b in BAD])
def test_bad_scenario_names_file_key_and_reason(tmp_path, case, text, pattern):
    p = write(tmp_path, text, f"{case}.toml")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p)
    msg = str(exc.value)
    assert str(p) in msg, msg           # the file
    if pattern:
        assert re.search(pattern, msg), msg


def test_every_problem_is_reported(tmp_path):
    p = write(tmp_path, '[controller]\ntype = "vsofc"\nlamda = 1.0\n[actuator]\ntorqe = 1\n')
    msg = str(pytest.raises(ScenarioError, load_scenario, p).value)
    assert "controller.lamda" in msg and "actuator.torqe" in msg and "torque_limit_Nm" in msg


def test_unknown_name_suggests_a_shipped_one():
    with pytest.raises(ScenarioError, match=r"did you mean 'vsofc-sc-is'"):
        load_scenario("vsofc-sc-si")
    with pytest.raises(ScenarioError, match=r"no such scenario file"):
        load_scenario("missing/dir/case.toml")


def test_scenario_error_is_a_value_error():
    assert issubclass(ScenarioError, ValueError)
    with pytest.raises(ValueError):
        Scenario.from_dict({"controller": {"type": "pid", "kp": -1.0}}, source="inline")


# --------------------------------------------------------------------------------------------
# Red-team values of issue 9: each is a ScenarioError naming the file and the key path
# --------------------------------------------------------------------------------------------
VS = '[controller]\ntype = "vsofc"\n'
RED_TEAM = [
    ("bandwidth-huge", VS + '[reference]\nbandwidth = 1e300\n', r"reference\.bandwidth = 1e\+300: .*Nyquist"),
    ("kp-huge", VS + '[reference]\nkp = 1e300\n', r"reference\.kp = 1e\+300"),
    ("damping-ulp-below-1", VS + '[plant]\ndamping = 0.9999999999999999\n', r"plant\.damping: .*overdamped"),
    ("true-plant-overdamped", VS + '[uncertainty]\ndamping_scale = 249.99999\n', r"uncertainty\.damping_scale: .*overdamped"),
    ("hold-huge", VS + '[disturbance]\nhold_s = 1e300\n', r"disturbance\.hold_s = 1e\+300: longer than the run"),
    ("hold-off-grid", VS + '[disturbance]\nhold_s = 0.0015\n', r"disturbance\.hold_s = 0\.0015: must be a positive multiple of dt_s"),
    ("seed-5000-digits", 'seed = ' + '9' * 5000 + '\n' + VS, r"line 1, key seed =.*64-bit"),
    ("seed-65-bit", 'seed = 18446744073709551616\n' + VS, r"seed = 18446744073709551616: outside the 64-bit"),
    ("type-array", '[controller]\ntype = []\n', r"controller\.type = .*must be one of .*'pid'.*'vsofc'"),
    ("table-as-array", 'plant = [1, 2]\n' + VS, r"plant = \[1, 2\]: wrong type"),
    ("array-as-number", 'dt_s = [0.001]\n' + VS, r"dt_s = \[0\.001\]: wrong type"),
    ("false-string", VS + '[reference]\nrigid = "false"\n', r"reference\.rigid = \"false\": wrong type"),
    ("bool-as-number", 'dt_s = true\n' + VS, r"dt_s = true: wrong type"),
    ("string-as-number", 'duration_s = "60"\n' + VS, r"duration_s = \"60\": wrong type"),
    ("nan", VS + '[actuator]\ntorque_limit_Nm = nan\n', r"actuator\.torque_limit_Nm = nan: .*finite"),
    ("inf", 'dt_s = inf\n' + VS, r"dt_s = inf: .*finite"),
    ("nan-in-list", VS + '[uncertainty]\nfrequency_scale = [1.0, nan]\n', r"uncertainty\.frequency_scale\[1\] = nan"),
    ("deep-nesting", 'x = ' + '[' * 5000 + ']' * 5000 + '\n' + VS, r"line 1, key x =.*nested too deeply"),
    ("target-huge", VS + '[reference]\ntarget_deg = 1e308\n', r"reference\.target_deg = 1e\+308"),
    ("target-tiny", VS + '[reference]\ntarget_deg = 1e-300\n', r"reference\.target_deg = 1e-300: below 5\.73e-08 deg"),
    ("command-angle-tiny", VS + '[command]\ntype = "versine"\nangle_deg = 1e-9\nduration_s = 2.0\n', r"command\.angle_deg = 1e-09: below 5\.73e-08 deg"),
    ("D_B-above-nyquist", VS + '[uncertainty]\ninput_gain_amplitude = 0.1\ninput_gain_frequency_rad_s = 1e300\n', r"uncertainty\.input_gain_frequency_rad_s = 1e\+300: .*Nyquist.*smaller dt_s"),
    ("sinusoid-above-nyquist", VS + '[disturbance]\nkind = "sinusoid"\nfrequency_rad_s = 4000.0\n', r"disturbance\.frequency_rad_s = 4000\.0: .*Nyquist"),
    ("vtol-tiny", VS + '[shaper]\nmodes = ["ei:3:0.004"]\nvtol = 1e-320\n', r"shaper\.vtol = 1e-320"),
    ("run-too-long", 'dt_s = 1e-300\n' + VS, r"duration_s = 60\.0 at dt_s = 1e-300 .*more than"),
    ("dt-too-coarse", 'dt_s = 0.5\n' + VS, r"dt_s = 0\.5: .*too coarse for mode 5"),
    ("shaper-off-grid", 'dt_s = 0.02\n' + VS + '[plant]\nn_modes = 2\n[shaper]\n'
     'modes = ["zv:100:0"]\n', r"shaper\.modes\[0\]: .*too coarse"),
]


@pytest.mark.parametrize("case,text,pattern", RED_TEAM, ids=[c[0] for c in RED_TEAM])
def test_red_team_values_are_scenario_errors(tmp_path, case, text, pattern):
    # truth: docs/develop.md "Errors" -- the file, the key path, the value and the reason
    p = write(tmp_path, text, name=f"{case}.toml")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: "), msg
    assert re.search(pattern, msg), msg


def test_not_utf8_and_unreadable(tmp_path):
    p = tmp_path / "latin1.toml"
    p.write_bytes(VS.encode() + b'description = "caf\xe9"\n')
    with pytest.raises(ScenarioError, match=r"not UTF-8 text: byte 0xe9 .*line 3"):
        load_scenario(p)
    with pytest.raises(ScenarioError, match="not a regular file"):
        load_scenario(tmp_path)
    with pytest.raises(ScenarioError, match="not a file name"):
        load_scenario("a\0b")
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / ("x" * 5000 + ".toml"))


def test_strict_values_round_trip(tmp_path):
    # truth: a value that loads is the value the run uses (no coercion, no silent default)
    p = write(tmp_path, 'seed = 9223372036854775807\n' + VS + 'lam = 1\n[reference]\n'
              'rigid = false\n')
    sc = load_scenario(p)
    assert sc.seed == 2**63 - 1 and sc.build().seed == 2**63 - 1
    assert sc.controller.lam == 1.0 and sc.reference.rigid is False
    assert tomllib.loads(sc.resolved_toml())["seed"] == 2**63 - 1


def test_lti_section_with_two_inputs_realises_both_transfer_functions():
    # Truth: python-control's own SISO transfer functions num_i/den evaluated at test points;
    # the two-input [e, e'] system the loader builds (without Slycot) must have the same
    # frequency response from each input.
    import control

    import tomllib
    from pathlib import Path

    from flexslew.scenario import load_scenario
    path = Path(__file__).resolve().parents[1] / "examples" / "pd-notch-is.toml"
    run = load_scenario(str(path)).build()
    sys_ = run.controller.system
    doc = tomllib.loads(path.read_text())["controller"]
    for s in (0.3j, 1.0 + 2.0j, 3.694j, 20j):
        g = np.asarray(sys_(s)).reshape(-1)
        for i, n in enumerate(doc["num"]):
            want = complex(control.tf(n, doc["den"])(s))
            assert abs(g[i] - want) <= 1e-10 * max(1.0, abs(want))


# --------------------------------------------------------------------------------------------
# Text from someone else's file reaches the terminal (found by a red-team pass: a description
# holding ESC sequences changed the window title and the colours of `flexslew simulate`)
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("char", ["\x1b", "\r", "\x00", "\x07", "\x7f", "\x9b"])
@pytest.mark.parametrize("where", ["description", "shaper", "key"])
def test_control_characters_in_a_scenario_are_refused(tmp_path, char, where):
    esc = "\\u%04x" % ord(char)
    text = {"description": f'description = "a{esc}b"\n' + MINIMAL,
            "shaper": MINIMAL + f'[shaper]\nmodes = ["zv:1.0{esc}"]\n',
            "key": MINIMAL + f'"x{esc}" = 1\n'}[where]
    p = write(tmp_path, text)
    msg = str(pytest.raises(ScenarioError, load_scenario, p).value)
    assert f"control character U+{ord(char):04X}" in msg, msg
    assert char not in msg                      # the error itself prints it escaped
    if where != "key":
        assert {"description": "description", "shaper": "shaper.modes[0]"}[where] in msg


def test_tabs_newlines_and_brackets_are_text(tmp_path):
    from typer.testing import CliRunner

    from flexslew.cli import app

    p = write(tmp_path, 'description = """two\tcolumns\nand [bold]markup[/bold]"""\n'
                        'duration_s = 1.0\n' + MINIMAL)
    assert load_scenario(p).description == "two\tcolumns\nand [bold]markup[/bold]"
    out = CliRunner().invoke(app, ["simulate", str(p)])
    assert out.exit_code == 0, out.output
    assert "[bold]markup[/bold]" in out.output          # shown as written, not as markup


def test_a_sinusoid_that_is_not_there_is_not_checked(tmp_path):
    # found by a red-team pass: a slow plant at dt_s = 1 without [uncertainty] was refused for
    # the default frequency (4 rad/s) of D_B's sinusoid, whose amplitude is 0; the engine
    # refuses an aliased sinusoid that a run or a campaign's sample does have
    import flexslew as fs

    base = ('dt_s = 1.0\nduration_s = 100.0\n[plant]\nmodel = "explicit"\nJ = 1200.0\n'
            'frequencies = [0.05]\ncoupling = [1.0]\n[nominal]\ndesign_modes = 1\n'
            '[reference]\ntarget_deg = 30.0\nbandwidth = 0.005\n'
            '[actuator]\ntorque_limit_Nm = 0.2\n[controller]\ntype = "pid"\ntune = true\n')
    run = load_scenario(write(tmp_path, base)).build()
    assert run.uncertainty.input_gain_frequency * 1.0 >= math.pi      # the default, unused
    with pytest.raises(ScenarioError, match=r"input_gain_frequency_rad_s = 4\.0: .*Nyquist"):
        load_scenario(write(tmp_path, base + '[uncertainty]\ninput_gain_amplitude = 0.2\n',
                            "amp.toml"))
    u = fs.Uncertainty(input_gain_amplitude=0.2, input_gain_frequency=4.0)
    with pytest.raises(fs.SimulationError, match=r"input_gain_frequency = 4\.0 .*Nyquist"):
        fs.simulate(run.plant, run.controller, uncertainty=u, duration=10.0, dt=1.0)
    d = fs.Disturbance(kind="sinusoid", amplitude=0.01, frequency=4.0)
    with pytest.raises(fs.SimulationError, match=r"disturbance frequency = 4\.0 .*Nyquist"):
        fs.simulate(run.plant, run.controller, disturbance=d, duration=10.0, dt=1.0)



def test_a_one_mode_plant_needs_no_nominal_section(tmp_path):
    # found by a red-team pass: the default design_modes = 2 refused a 1-mode plant; unset, it
    # is every mode of a plant with fewer than 2, and the resolved file says so
    one = ('duration_s = 2.0\n[plant]\nmodel = "explicit"\nJ = 1200.0\nfrequencies = [0.5]\n'
           'coupling = [1.0]\n[controller]\ntype = "pid"\ntune = true\n'
           '[actuator]\ntorque_limit_Nm = 0.2\n')
    sc = load_scenario(write(tmp_path, one))
    assert sc.nominal.design_modes == 1
    again = load_scenario(write(tmp_path, sc.resolved_toml(), "again.toml"))
    assert tomllib.loads(sc.resolved_toml())["nominal"]["design_modes"] == 1
    assert sc.simulate() == again.simulate()
    with pytest.raises(ScenarioError, match=r"nominal\.design_modes = 2: the plant has only 1"):
        load_scenario(write(tmp_path, one + "[nominal]\ndesign_modes = 2\n", "two.toml"))
