"""flexslew.analysis: linear analysis of the slew loop (issue 10, item 5).

Independent truths: the closed forms of a rigid body under PD (continuous: the roots of
J s^2 + kd s + kp and the crossover of |kd s + kp| = J w^2; discrete: the closed-loop quadratic
of the exact ZOH and L(-1) = -kd dt / (2 J)); python-control's own ``stability_margins`` and
``feedback`` on a loop assembled here from ``to_control()`` and ``control.c2d`` (not from the
module's modal ZOH); each controller's own Python step (``output``/``update``), differentiated;
the definition of a gain margin (scaling the gains across it flips stability); and the compiled
engine (``simulate``): a loop reported unstable diverges at the rate its poles give, a stable
one settles.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

control = pytest.importorskip("control")

from flexslew.actuator import Actuator  # noqa: E402
from flexslew.analysis import analyse, analyse_scenario, linearise, plot_analysis  # noqa: E402
from flexslew.controllers import (VSOFC, LTIController, PIDAntiWindup,  # noqa: E402
                                  PythonController, Signals, pd_notch)
from flexslew.disturbance import Disturbance  # noqa: E402
from flexslew.engine import simulate  # noqa: E402
from flexslew.errors import ControllerError, ScenarioError, SimulationError  # noqa: E402
from flexslew.model import FlexibleSpacecraft  # noqa: E402

DT = 1e-3
PAPER = FlexibleSpacecraft.paper()


def same_set(a, b, tol):
    """The two multisets of complex numbers match one to one within ``tol`` (absolute)."""
    from scipy.optimize import linear_sum_assignment
    a, b = np.asarray(a, complex), np.asarray(b, complex)
    assert a.size == b.size
    d = np.abs(a[:, None] - b[None, :])
    r, c = linear_sum_assignment(d)
    return float(d[r, c].max()) <= tol


# --- rigid body under PD: closed forms -------------------------------------------------------
@pytest.mark.parametrize("J,kp,kd", [(30.0, 0.675, 8.1), (2.0, 3.0, 0.5), (100.0, 1.0, 40.0)])
def test_rigid_pd_continuous_closed_form(J, kp, kd):
    # truth: poles = roots of J s^2 + kd s + kp; L = (kd s + kp) / (J s^2), |L| = 1 at
    # w_c^2 = (kd^2 + sqrt(kd^4 + 4 J^2 kp^2)) / (2 J^2), PM = atan(kd w_c / kp); the phase
    # never reaches -180 deg for w > 0 (GM infinite).
    a = analyse(PIDAntiWindup(kp=kp, ki=0.0, kd=kd), FlexibleSpacecraft(J, []), dt=DT,
                continuous=True)
    assert a.stable and a.dt == 0.0
    assert same_set(a.poles, np.roots([J, kd, kp]), 1e-9 * max(1.0, kd / J))
    wc = math.sqrt((kd ** 2 + math.sqrt(kd ** 4 + 4 * J ** 2 * kp ** 2)) / (2 * J ** 2))
    assert a.phase_margin_frequency == pytest.approx(wc, rel=1e-9)
    assert a.phase_margin_deg == pytest.approx(math.degrees(math.atan(kd * wc / kp)), abs=1e-7)
    assert a.gain_margin == math.inf and a.phase_crossings == ()


def test_rigid_pid_lower_gain_margin_closed_form():
    # truth: L = (kd s^2 + kp s + ki) / (J s^3) is real and negative where ki = kd w^2, there
    # L = -kp / (J w^2): lower gain margin J ki / (kd kp) at w = sqrt(ki / kd)
    J, kp, ki, kd = 30.0, 0.675, 3e-4, 8.1
    a = analyse(PIDAntiWindup(kp=kp, ki=ki, kd=kd), FlexibleSpacecraft(J, []), dt=DT,
                continuous=True)
    assert a.stable
    assert a.lower_gain_margin_frequency == pytest.approx(math.sqrt(ki / kd), rel=1e-9)
    assert a.lower_gain_margin == pytest.approx(J * ki / (kd * kp), rel=1e-9)
    assert same_set(a.poles, np.roots([J, kd, kp, ki]), 1e-9)


def test_sampling_costs_half_a_sample_of_phase():
    # truth: the ZOH is a delay of dt/2 at low frequency: the discrete phase margin is the
    # continuous one less w_c dt / 2 (rad), to O((w_c dt)^2)
    for c in (PIDAntiWindup(), VSOFC(switching="tanh"), pd_notch(PAPER, method="zoh")):
        d = analyse(c, PAPER, dt=DT)
        k = analyse(c, PAPER, dt=DT, continuous=True)
        shift = math.degrees(k.phase_margin_frequency * DT / 2)
        assert k.phase_margin_deg - d.phase_margin_deg == pytest.approx(shift, rel=0.02)


@settings(max_examples=30, deadline=5000)
@given(J=st.floats(1.0, 1000.0), kp=st.floats(1e-3, 10.0), kd=st.floats(1e-2, 100.0))
def test_rigid_pd_discrete_closed_form(J, kp, kd):
    # truth: x = [theta, theta'], Phi = [[1, dt], [0, 1]], Gam = [dt^2/2J, dt/J], u = -kp theta -
    # kd theta': z^2 - (2 - kp dt^2/2J - kd dt/J) z + (1 - kd dt/J + kp dt^2/2J); on the unit
    # circle L(z) = kp dt^2 (z+1) / (2J (z-1)^2) + kd dt / (J (z-1)), real at Nyquist:
    # L(-1) = -kd dt / (2J), so GM = 2J / (kd dt) at pi/dt (the only phase crossover).
    dt = DT
    a = analyse(PIDAntiWindup(kp=kp, ki=0.0, kd=kd), FlexibleSpacecraft(J, []), dt=dt)
    c1 = 2 - kp * dt ** 2 / (2 * J) - kd * dt / J
    c0 = 1 - kd * dt / J + kp * dt ** 2 / (2 * J)
    assert same_set(a.poles, np.roots([1.0, -c1, c0]), 1e-9)
    stable = bool(np.all(np.abs(np.roots([1.0, -c1, c0])) < 1.0))
    assert a.stable == stable
    assert a.gain_margin == pytest.approx(2 * J / (kd * dt), rel=1e-9)
    assert a.gain_margin_frequency == pytest.approx(math.pi / dt, rel=1e-12)

    def L(w):
        z = np.exp(1j * w * dt)
        return kp * dt ** 2 * (z + 1) / (2 * J * (z - 1) ** 2) + kd * dt / (J * (z - 1))
    assert abs(L(a.phase_margin_frequency)) == pytest.approx(1.0, abs=1e-8)
    pm = math.degrees(np.angle(L(a.phase_margin_frequency))) + 180.0
    assert a.phase_margin_deg == pytest.approx(pm, abs=1e-6)


# --- python-control on the same loop, assembled independently --------------------------------
def test_margins_match_python_control_continuous():
    # truth: control.stability_margins (polynomial method, reliable in continuous time) on
    # L = [kp, kd] * plant.to_control(): every gain crossover and its phase margin
    kp, kd = 0.675, 8.1
    L = control.ss([], [], [], [[kp, kd]]) * PAPER.to_control()
    gm, pm, sm, wpc, wgc, wms = control.stability_margins(L, returnall=True)
    a = analyse(PIDAntiWindup(kp=kp, ki=0.0, kd=kd), PAPER, dt=DT, continuous=True)
    mine = sorted(c.frequency for c in a.gain_crossings)
    assert np.allclose(mine, np.sort(wgc), rtol=1e-6)
    for c in a.gain_crossings:
        j = int(np.argmin(np.abs(np.asarray(wgc) - c.frequency)))
        assert ((c.value - pm[j] + 180.0) % 360.0 - 180.0) == pytest.approx(0.0, abs=1e-4)
    assert len(gm) == 0 and a.gain_margin == math.inf
    assert a.stability_margin == pytest.approx(min(sm), rel=1e-3)


@pytest.mark.parametrize("make,lag", [
    (lambda: PIDAntiWindup(), 0.0),
    (lambda: PIDAntiWindup(), 0.2),
    (lambda: pd_notch(PAPER), 0.0),
    (lambda: VSOFC(switching="tanh"), 0.05),
])
def test_poles_match_control_feedback_discrete(make, lag):
    # truth: the closed loop of control.c2d(plant.to_control(), dt, 'zoh') (scipy's expm, not
    # the module's modal ZOH) with the controller assembled here by hand, control.feedback;
    # the kernel's lag T_k = a T_(k-1) + (1 - a) u_k is (1 - a) z / (z - a), a = exp(-dt/tau)
    c = make()
    Pd = control.c2d(PAPER.to_control(), DT, "zoh")
    if lag:
        a_ = math.exp(-DT / lag)
        Pd = Pd * control.ss(control.tf([1 - a_, 0.0], [1.0, -a_], DT))
    if isinstance(c, PIDAntiWindup):       # u = -(kp + ki dt / (z - 1)) theta - kd theta'
        K = control.ss([[1.0]], [[c.ki * DT, 0.0]], [[1.0]], [[c.kp, c.kd]], DT)
    elif isinstance(c, VSOFC):             # u = -(k beta / b_hat) (lam theta + theta')
        g = (c.delta_bar + c.eta) / (1 - c.delta_B) * c.beta / PAPER.nominal_input_gain()
        K = control.ss([], [], [], [[g * c.lam, g]], DT)
    else:                                  # u = K_sys [e, e'], e = -theta
        K = control.c2d(c.system if isinstance(c.system, control.StateSpace)
                        else control.ss(c.system), DT, c.method)
    cl = control.feedback(Pd, K)           # negative feedback u = -K y
    a = analyse(c, PAPER, dt=DT, actuator=Actuator(lag=lag))
    assert a.stable
    assert same_set(a.poles, control.poles(cl), 1e-8)
    # the loop's response at the reported crossover, from python-control's own evaluation
    Lp = K * Pd
    z = np.exp(1j * a.phase_margin_frequency * DT)
    val = complex(np.squeeze(Lp(z)))
    assert abs(val) == pytest.approx(1.0, abs=1e-6)
    assert math.degrees(np.angle(val)) + 180.0 == pytest.approx(a.phase_margin_deg, abs=1e-4)


def test_gain_margins_are_where_stability_flips():
    # truth: the definition: the loop gain scaled by GM (1 +- 1e-3) is unstable / stable, and
    # by the lower margin (1 -+ 1e-2) the same (the PID's integrator makes the paper loop
    # conditionally stable)
    c = PIDAntiWindup()
    a = analyse(c, PAPER, dt=DT)
    assert a.stable and 1 < a.gain_margin < math.inf and 0 < a.lower_gain_margin < 1

    def stable(g):
        return analyse(PIDAntiWindup(kp=c.kp * g, ki=c.ki * g, kd=c.kd * g), PAPER,
                       dt=DT).stable
    assert stable(a.gain_margin * (1 - 1e-3)) and not stable(a.gain_margin * (1 + 1e-3))
    assert stable(a.lower_gain_margin * (1 + 1e-2))
    assert not stable(a.lower_gain_margin * (1 - 1e-2))


# --- each linearisation reproduces its controller's own step ---------------------------------
def _step(c, x, y, dt, b_hat):
    sig = Signals(y=np.asarray(y, float), r_s=0.0, theta_m=0.0, theta_m_rate=0.0, T_m=0.0)
    u, _ = c.output(x, sig, b_hat, dt)
    return u, np.asarray(c.update(x, sig, b_hat, u, u, dt), float)   # unsaturated: T = u_c


@pytest.mark.parametrize("make", [
    lambda: PIDAntiWindup(),
    lambda: pd_notch(PAPER),
    lambda: LTIController(control.tf([2.0, 1.0], [1.0, 3.0]), inputs="angle"),
    lambda: VSOFC(switching="tanh", compensator=True, Pi=0.3, H=0.2, d_star=0.01),
])
def test_linearisation_is_the_controllers_own_step(make):
    # truth: the controller's Python output/update (the kernel's reference step), about zero
    # reference: exact for the linear laws, the Jacobian (central differences) for tanh
    c = make()
    b_hat = PAPER.nominal_input_gain()
    lin = linearise(c, PAPER, dt=DT)
    rng = np.random.default_rng(7)
    if isinstance(c, VSOFC):               # the states [w, gamma]; w at w*, gamma the state
        h = 1e-9
        x0 = np.array([c.d_star / c.lam0, 0.0])
        J = np.zeros((2, 3))               # d(u, gamma+) / d(theta, theta', gamma)
        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            up, xp = _step(c, x0 + [0.0, e[2]], e[:2], DT, b_hat)
            um, xm = _step(c, x0 - [0.0, e[2]], -e[:2], DT, b_hat)
            J[0, j] = (up - um) / (2 * h)
            J[1, j] = (xp[1] - xm[1]) / (2 * h)
        assert np.allclose(J[0, :2], lin.D[0], rtol=1e-6)
        assert J[0, 2] == pytest.approx(lin.C[0, 0], rel=1e-6)
        assert np.allclose(J[1, :2], lin.B[0], atol=1e-9)
        assert J[1, 2] == pytest.approx(lin.A[0, 0], rel=1e-9)
        return
    n = lin.A.shape[0]
    for _ in range(5):
        x = rng.standard_normal(n)
        y = rng.standard_normal(2)
        u, xn = _step(c, x, y, DT, b_hat)
        assert u == pytest.approx(float((lin.C @ x + lin.D @ y)[0]), rel=1e-12, abs=1e-12)
        assert np.allclose(xn, lin.A @ x + lin.B @ y, rtol=1e-12, atol=1e-14)


def test_vsofc_tanh_is_a_pd_on_the_output_error():
    # truth: the derivation: k = (delta_bar + eta) / (1 - delta_B), kp = k beta lam / b_hat,
    # kd = k beta / b_hat; the same loop as a PID with these gains and ki = 0; the compensator
    # adds only its decoupled pole exp(-sigma dt)
    v = VSOFC(switching="tanh")
    k = (v.delta_bar + v.eta) / (1 - v.delta_B)
    g = k * v.beta / PAPER.nominal_input_gain()
    a = analyse(v, PAPER, dt=DT)
    b = analyse(PIDAntiWindup(kp=g * v.lam, ki=0.0, kd=g), PAPER, dt=DT)
    assert same_set(a.poles, b.poles, 1e-12)
    c = analyse(VSOFC(switching="tanh", compensator=True), PAPER, dt=DT)
    assert same_set(c.poles, np.append(b.poles, math.exp(-v.sigma * DT)), 1e-12)
    assert c.phase_margin_deg == pytest.approx(b.phase_margin_deg, abs=1e-9)


# --- per-mode damping ------------------------------------------------------------------------
def test_mode_damping_follows_each_mode():
    # truth: a mode with zero coupling is invisible to the loop: its closed-loop pole is its
    # open-loop pole exactly (2 rad/s, zeta 0.01); every mode's closed-loop pole is a closed-loop
    # pole; collocated PD adds damping to the coupled mode
    plant = FlexibleSpacecraft(30.0, [0.0, 2.0], [2.0, 5.0], [0.01, 0.002])
    for cont in (False, True):
        a = analyse(PIDAntiWindup(kp=2.0, ki=0.0, kd=20.0), plant, dt=DT, continuous=cont)
        m1, m2 = a.modes
        assert m1.open_loop_frequency == pytest.approx(2.0, rel=1e-9)
        assert m1.closed_loop_frequency == pytest.approx(2.0, rel=1e-9)
        assert m1.closed_loop_damping == pytest.approx(0.01, rel=1e-7)
        assert m2.closed_loop_damping > 2 * m2.open_loop_damping
        for m in a.modes:
            s = m.closed_loop_frequency * (-m.closed_loop_damping
                                           + 1j * math.sqrt(1 - m.closed_loop_damping ** 2))
            assert np.min(np.abs(a.poles_s - s)) < 1e-6 * m.closed_loop_frequency


# --- the time domain: the compiled engine -----------------------------------------------------
FREE = dict(actuator=Actuator(torque_limit=1e12), disturbance=Disturbance(kind="none"))


def test_unstable_loop_diverges_at_its_pole_rate():
    # truth: simulate (the compiled loop): gains 1.01x the discrete gain margin; the continuous
    # analysis calls the same loop stable (no sampling, infinite GM) and is wrong; the
    # oscillation grows per sample by the largest |z| (the torque stays unsaturated)
    c0 = PIDAntiWindup(ki=0.0)
    g = 1.01 * analyse(c0, PAPER, dt=DT).gain_margin
    c = PIDAntiWindup(kp=c0.kp * g, ki=0.0, kd=c0.kd * g, anti_windup=False)
    a = analyse(c, PAPER, dt=DT)
    assert not a.stable and analyse(c, PAPER, dt=DT, continuous=True).stable
    rho = float(np.max(np.abs(a.poles)))
    r = simulate(PAPER, c, duration=0.9, dt=DT, **FREE)
    assert np.abs(r.torque).max() < 1e12          # never saturated: the linear loop
    w = np.abs(np.diff(r.theta_rate))          # the Nyquist-frequency component dominates
    k1, k2 = 400, 890
    rate = (math.log(w[k2 - 20:k2].max()) - math.log(w[k1 - 20:k1].max())) / (k2 - k1)
    assert rate == pytest.approx(math.log(rho), rel=1e-3)
    assert w[k2 - 20:k2].max() > 1e4 * w[k1 - 20:k1].max()


def test_stable_loop_settles():
    # truth: simulate: the paper PD (reported stable, slowest pole decay -max Re s) settles on
    # the target, its error envelope shrinking at least as the slowest pole allows
    c = PIDAntiWindup(ki=0.0)
    a = analyse(c, PAPER, dt=DT)
    assert a.stable
    alpha = -float(np.max(a.poles_s.real))
    r = simulate(PAPER, c, duration=120.0, dt=DT, **FREE)
    err = np.abs(r.theta - r.command)
    k = lambda t: int(round(t / DT))  # noqa: E731
    e60, e120 = err[k(50):k(60)].max(), err[k(110):].max()
    assert e120 < 1e-3 * abs(r.command[-1])
    assert e120 <= e60 * math.exp(-alpha * 50.0) * 1.5


# --- bad input -------------------------------------------------------------------------------
@dataclass(frozen=True)
class _MyLaw(PythonController):          # not registered: linearise refuses it by type anyway
    kind = "my_law_for_analysis"

    def output(self, x, sig, b_hat, dt):
        return -sig.y[0], ()

    def update(self, x, sig, b_hat, u_c, T, dt):
        return x


def test_bad_input_is_a_clear_error():
    with pytest.raises(ControllerError, match=r"switching = 'sign' has no linearisation.*tanh"):
        analyse(VSOFC(), PAPER, dt=DT)
    with pytest.raises(ControllerError, match="no linearisation known.*LTIController"):
        analyse(_MyLaw(), PAPER, dt=DT)
    Kd = control.ss([], [], [], [[1.0, 8.0]], DT)
    with pytest.raises(ControllerError, match="discrete.*no continuous-time form"):
        analyse(LTIController(Kd), PAPER, dt=DT, continuous=True)
    with pytest.raises(ControllerError, match=r"system.dt = 0.002 s: differs from the run"):
        analyse(LTIController(control.ss([], [], [], [[1.0, 8.0]], 2e-3)), PAPER, dt=DT)
    with pytest.raises(SimulationError, match="plant = .*FlexibleSpacecraft"):
        analyse(PIDAntiWindup(), "paper", dt=DT)
    with pytest.raises(SimulationError, match="dt"):
        analyse(PIDAntiWindup(), PAPER, dt=-1.0)
    with pytest.raises(SimulationError, match="continuous"):
        analyse(PIDAntiWindup(), PAPER, dt=DT, continuous="yes")
    with pytest.raises(ControllerError, match=r"scenario vsofc: \[controller\]: .*sign"):
        analyse_scenario("vsofc")
    with pytest.raises(ScenarioError):
        analyse_scenario("no-such-scenario")


def test_actuator_lag_is_in_the_loop():
    # truth: a first-order lag costs phase at the crossover: atan(w_c tau) to first order
    plain = analyse(PIDAntiWindup(ki=0.0), PAPER, dt=DT, continuous=True)
    lag = analyse(PIDAntiWindup(ki=0.0), PAPER, dt=DT, continuous=True,
                  actuator=Actuator(lag=0.05))
    drop = plain.phase_margin_deg - lag.phase_margin_deg
    assert drop == pytest.approx(math.degrees(math.atan(plain.phase_margin_frequency * 0.05)),
                                 rel=0.05)
    assert len(lag.poles) == len(plain.poles) + 1


# --- the figure and the command -------------------------------------------------------------
def test_plot_written_through_outdir(tmp_path):
    a = analyse(pd_notch(PAPER), PAPER, dt=DT)
    out = tmp_path / "sub" / "loop.png"
    plot_analysis(a, out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from flexslew.errors import OutputError
    with pytest.raises(OutputError, match="unknown image format"):
        plot_analysis(a, tmp_path / "loop.xyz")


def _app():
    import typer

    from flexslew.cli import _Root
    from flexslew.cli import analyse as mod
    app = typer.Typer(cls=_Root)
    mod.register(app)

    @app.callback()
    def _root():
        pass
    return app


def test_cli_analyse(tmp_path):
    from typer.testing import CliRunner
    app, run = _app(), CliRunner()
    res = run.invoke(app, ["analyse", "pid-awc", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    a = analyse_scenario("pid-awc")
    assert d["stable"] is True and d["time"] == "discrete"
    assert d["gain_margin"] == pytest.approx(a.gain_margin, rel=1e-12)
    assert d["phase_margin_deg"] == pytest.approx(a.phase_margin_deg, rel=1e-12)
    assert len(d["poles"]) == len(a.poles) and len(d["modes"]) == PAPER.n_modes
    res = run.invoke(app, ["analyse", "vsofc-sc-is-tanh", "--continuous", "--plot",
                           str(tmp_path / "f.svg")])
    assert res.exit_code == 0, res.output
    assert "stable" in res.stdout and "phase margin" in res.stdout
    assert (tmp_path / "f.svg").read_bytes().lstrip().startswith(b"<?xml")
    for args, msg in ((["vsofc"], "sign"), (["nope"], "nope"),
                      (["pid-awc", "--plot", str(tmp_path / "x.foo")], "unknown image format")):
        res = run.invoke(app, ["analyse", *args])
        assert res.exit_code == 2 and "error:" in res.output and msg in res.output


def test_docs_quote_the_measured_margins():
    # truth: docs/analysis.md quotes the current output of docs/make_analysis_tables.py: the
    # same text, every number to one unit in the last digit shown (tests/doctables.py)
    import subprocess
    import sys
    from pathlib import Path

    from doctables import assert_quoted
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, str(root / "docs" / "make_analysis_tables.py")],
                         capture_output=True, text=True, check=True, cwd=root).stdout
    assert out.strip()
    assert_quoted(out, (root / "docs" / "analysis.md").read_text(), "docs/analysis.md",
                  "docs/make_analysis_tables.py")
