"""Speed and accuracy of ``flexslew.simulate`` on the VSOFC + compensator + shaper case (issue 4).

Not a test: run it by hand, ``python benchmarks/bench_simulate.py [--json]``. Every number comes
from the same run on the same machine, so the ratios are what to read.

The case: the paper's plant (5 modes), ``VSOFC(compensator=True, switching="tanh")``, the paper's
shaper (ZVDD on mode 1 * ZV on mode 2), the default reference, +-0.5 N m, 60 s at 1 kHz. The timed
runs have no disturbance, so that all three methods integrate the same loop (a continuous
integrator cannot take a held random torque cheaply).

Methods timed:
- flexslew ``simulate`` warm (best of N), cold (a fresh process with a fresh ``NUMBA_CACHE_DIR``:
  ``import flexslew; simulate(...)``), cached start (a second process with the same cache dir);
- python-control ``input_output_response`` on the loop written as one ``nlsys`` (plant, reference
  model, controller states w and gamma; the shaped command as a function of t), default tolerances;
- SciPy ``solve_ivp`` RK45 with ``max_step = 1 ms`` on the same right-hand side.
Each baseline runs three times, each call between two best-of-5 timings of ``simulate``: the
ratio of the best times, and the paired ratio (a call over ``simulate`` at the same moment,
median of the three), which this shared machine's speed swings move less.

Accuracy, like with like:
(i) flexslew against the same sampled controller with the plant integrated by DOP853 (rtol 1e-12)
    between samples (``engine_reference``, mode "sampled", with the Gaussian disturbance and the
    paper's D_B(t)), on a shorter horizon (``--short``, default 5 s: 5000 DOP853 restarts);
(ii) everything against the continuous-time loop (tanh, no disturbance) by DOP853 at rtol 1e-12:
    flexslew's sample-and-hold error at four dt (O(dt)), python-control's and RK45's errors beside it.
Errors are max |theta| error (rad) and max modal error over all five q_i (q, dimensionless modal
coordinate) on the 1 ms grid (the dt table: on the common 4 ms grid).

Bare arithmetic: a minimal compiled loop doing only the block-diagonal ZOH update and the two
outputs theta, theta' per step with a precomputed input (open loop), and the same with the input
closed through a linear law on theta, theta' (so each step waits for the previous one, as in the
real loop).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

DT = 1e-3
DURATION = 60.0
DTS = (4e-3, 2e-3, 1e-3, 5e-4)

CHILD = r"""
import time
t0 = time.perf_counter()
import flexslew
from flexslew.shaping import paper_shaper
r = flexslew.simulate(flexslew.FlexibleSpacecraft.paper(),
                      flexslew.VSOFC(compensator=True, switching="tanh"), shaper=paper_shaper(),
                      duration={duration}, dt={dt}, disturbance=flexslew.Disturbance.none())
print(time.perf_counter() - t0)
"""


def case():
    import flexslew as fs
    from flexslew.shaping import paper_shaper
    return dict(plant=fs.FlexibleSpacecraft.paper(),
                controller=fs.VSOFC(compensator=True, switching="tanh"),
                shaper=paper_shaper(), reference=fs.ReferenceModel())


CPU = {}


def captured_call(run):
    """The positional and keyword arguments of the compiled ``_kernels.closed_loop`` call that
    ``run()`` makes (the call itself runs as usual)."""
    import flexslew._kernels as K

    cap = {}
    real = K.closed_loop

    def spy(*a, **k):
        cap["a"], cap["k"] = a, k
        return real(*a, **k)
    K.closed_loop = spy
    try:
        run()
    finally:
        K.closed_loop = real
    return cap["a"], cap["k"]


def best(fn, repeat, name=None):
    """Best wall time of ``repeat`` calls (and, under ``name``, the best CPU time of all threads)."""
    ts, cs = [], []
    out = None
    for _ in range(repeat):
        c = time.process_time()
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
        cs.append(time.process_time() - c)
    if name:
        CPU[name] = min(cs)
    return min(ts), out


def paired(fn, ref, calls, name):
    """``calls`` calls of ``fn``, each between two best-of-5 timings of ``ref``: the best time
    of ``fn`` (CPU best under ``name``), its last output, and per call ``fn``'s time over the
    mean of ``ref``'s two timings around it."""
    ts, cs, ratios = [], [], []
    out = None
    for _ in range(calls):
        before, _ = best(ref, 5)
        c = time.process_time()
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
        cs.append(time.process_time() - c)
        after, _ = best(ref, 5)
        ratios.append(ts[-1] / (0.5 * (before + after)))
    CPU[name] = min(cs)
    return min(ts), out, ratios


# --- the continuous-time loop as one right-hand side (python-control and RK45) ------------------
def continuous_rhs(c):
    """``f(t, y)`` of the continuous loop; y = [x (12), x_m (6), w, gamma]."""
    plant, ctl, shaper, ref = c["plant"], c["controller"], c["shaper"], c["reference"]
    A, B, _, _ = plant.state_space()
    B = B[:, 0]
    model = ref.design_model(plant)
    Am, Bm, _, _ = model.state_space()
    Bm = Bm[:, 0]
    kp, kd = ref.gains(plant)
    n1, nm1 = plant.n_modes + 1, model.n_modes + 1
    nx, nm = A.shape[0], Am.shape[0]
    # one block matrix for the linear part: plant and reference (with its own PD law inside)
    Acl = np.zeros((nx + nm, nx + nm))
    Acl[:nx, :nx] = A
    Acl[nx:, nx:] = Am
    Acl[nx:, nx] -= kp * Bm
    Acl[nx:, nx + nm1] -= kd * Bm
    times = np.asarray(shaper.times, float)
    cum = np.concatenate([[0.0], np.cumsum(shaper.amplitudes)]) * ref.target
    b_hat = plant.nominal_input_gain()
    lam, lam0, beta, sigma = ctl.lam, ctl.lam0, ctl.beta, ctl.sigma
    k0 = (ctl.delta_bar + ctl.eta)
    inv1m = 1.0 / (1.0 - ctl.delta_B)
    lo, hi = -0.5, 0.5
    ny = nx + nm + 2
    dy = np.empty(ny)

    def f(t, y):
        rs = cum[np.searchsorted(times, t, side="right")]
        th, rt = y[0], y[n1]
        thm, rtm = y[nx], y[nx + nm1]
        w, gam = y[nx + nm], y[nx + nm + 1]
        Tm = kp * (rs - thm) - kd * rtm
        S = (rt - rtm) + lam * (th - thm)
        kg = (ctl.H * w + ctl.Pi * abs(S) + k0) * inv1m
        uc = Tm - (kg * math.tanh(beta * (S - gam)) + sigma * gam) / b_hat
        T = hi if uc > hi else (lo if uc < lo else uc)
        dy[:nx + nm] = Acl @ y[:nx + nm]
        dy[:nx] += B * T
        dy[nx:nx + nm] += Bm * (kp * rs)
        dy[nx + nm] = -lam0 * w + ctl.a * abs(S) + ctl.d_star
        dy[nx + nm + 1] = -sigma * gam + b_hat * (T - uc)
        return dy.copy()

    return f, ny, n1


def run_python_control(c, t):
    import control as ct
    f, ny, n1 = continuous_rhs(c)
    sys_ = ct.nlsys(lambda tt, x, u, params: f(tt, x), None, states=ny, inputs=0, outputs=ny,
                    name="closed_loop")

    def go():
        return ct.input_output_response(sys_, T=t, X0=np.zeros(ny))
    return go, n1


def run_rk45(c, t):
    from scipy.integrate import solve_ivp
    f, ny, n1 = continuous_rhs(c)

    def go():
        return solve_ivp(f, (t[0], t[-1]), np.zeros(ny), method="RK45", t_eval=t, max_step=1e-3)
    return go, n1


# --- bare arithmetic ------------------------------------------------------------------------------
def bare_loops():
    from numba import njit

    @njit(cache=False)
    def bare_open(steps, Phi, Gam, Cth, Crt, u, out_th, out_rt):
        nb = Phi.shape[0]
        n = 2 * nb
        xi = np.zeros(n)
        for k in range(steps + 1):
            th = 0.0
            rt = 0.0
            for i in range(n):
                th += Cth[i] * xi[i]
                rt += Crt[i] * xi[i]
            out_th[k] = th
            out_rt[k] = rt
            uk = u[k]
            for b in range(nb):
                x0 = xi[2 * b]
                x1 = xi[2 * b + 1]
                xi[2 * b] = Phi[b, 0] * x0 + Phi[b, 1] * x1 + Gam[2 * b] * uk
                xi[2 * b + 1] = Phi[b, 2] * x0 + Phi[b, 3] * x1 + Gam[2 * b + 1] * uk

    @njit(cache=False)
    def bare_closed(steps, Phi, Gam, Cth, Crt, r, out_th, out_rt):
        nb = Phi.shape[0]
        n = 2 * nb
        xi = np.zeros(n)
        for k in range(steps + 1):
            th = 0.0
            rt = 0.0
            for i in range(n):
                th += Cth[i] * xi[i]
                rt += Crt[i] * xi[i]
            out_th[k] = th
            out_rt[k] = rt
            uk = 1.6 * (r[k] - th) - 11.0 * rt
            for b in range(nb):
                x0 = xi[2 * b]
                x1 = xi[2 * b + 1]
                xi[2 * b] = Phi[b, 0] * x0 + Phi[b, 1] * x1 + Gam[2 * b] * uk
                xi[2 * b + 1] = Phi[b, 2] * x0 + Phi[b, 3] * x1 + Gam[2 * b + 1] * uk

    return bare_open, bare_closed


def measure(short: float, repeat: int):
    import flexslew as fs
    import flexslew._kernels as K
    from flexslew.discretise import modal_zoh
    from flexslew.engine_reference import simulate_reference

    c = case()
    steps = int(round(DURATION / DT))
    t = np.arange(steps + 1) * DT
    kw = dict(reference=c["reference"], shaper=c["shaper"], duration=DURATION, dt=DT,
              disturbance=fs.Disturbance.none())
    sim = lambda: fs.simulate(c["plant"], c["controller"], **kw)  # noqa: E731
    res = {}

    # cold and cached start: fresh processes, fresh cache dir
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        code = CHILD.format(duration=DURATION, dt=DT)
        out = [float(subprocess.run([sys.executable, "-c", code], env=env, check=True,
                                    capture_output=True, text=True).stdout.split()[-1])
               for _ in range(2)]
    res["flexslew_cold_s"], res["flexslew_cached_start_s"] = out

    # warm
    sim()
    res["flexslew_s"], r = best(sim, repeat, "flexslew")
    # and with the energy series read (simulate defers its pass to the first read, issue 13)
    res["flexslew_with_energy_s"], _ = best(lambda: sim().energy, repeat)

    # kernel alone: capture the arguments of the compiled call
    real = K.closed_loop
    a, akw = captured_call(sim)

    def kernel():
        a[-1][:] = -1
        real(*a, **akw)
    t_kernel, _ = best(kernel, 3 * repeat)
    res["ns_per_step"] = t_kernel / steps * 1e9
    # of which the energy pass after the loop (issue 13: the split of the kernel's cost)
    _, R, r0, _, _ = K._prepare(a[13], a[1], a[6], a[7], a[14])
    est = np.full(1, -1, dtype=np.int64)

    def energy():
        est[:] = -1
        K.energy_series(a[31], R, r0, a[30], est)
    t_energy, _ = best(energy, 3 * repeat)
    res["energy_ns_per_step"] = t_energy / steps * 1e9
    # simulate() defers the energy pass to the first read of SimResult.energy (issue 13, when
    # no E can be non-finite): the kernel above then excludes it; this figure includes it
    res["energy_deferred"] = akw.get("energy", True) is False
    res["kernel_with_energy_ns_per_step"] = res["ns_per_step"] + (
        res["energy_ns_per_step"] if res["energy_deferred"] else 0.0)

    # bare arithmetic
    z = modal_zoh(c["plant"], DT)
    bare_open, bare_closed = bare_loops()
    u = 0.1 * np.random.default_rng(0).standard_normal(steps + 1)
    o1, o2 = np.empty(steps + 1), np.empty(steps + 1)
    bargs = (steps, np.ascontiguousarray(z.Phi), z.Gam.copy(), z.Cth.copy(), z.Crt.copy())
    bare_open(*bargs, u, o1, o2)
    bare_closed(*bargs, r.command, o1, o2)
    t_open, _ = best(lambda: bare_open(*bargs, u, o1, o2), 3 * repeat)
    t_closed, _ = best(lambda: bare_closed(*bargs, r.command, o1, o2), 3 * repeat)
    res["bare_ns_per_step"] = t_open / steps * 1e9
    res["bare_closed_ns_per_step"] = t_closed / steps * 1e9
    res["kernel_over_bare"] = res["ns_per_step"] / res["bare_ns_per_step"]
    res["kernel_over_bare_closed"] = res["ns_per_step"] / res["bare_closed_ns_per_step"]
    res["kernel_with_energy_over_bare"] = (res["kernel_with_energy_ns_per_step"]
                                           / res["bare_ns_per_step"])
    res["simulate_ns_per_step"] = res["flexslew_s"] / steps * 1e9
    # the whole simulate() call against its compiled loop alone (issue 13: target <= 1.5)
    res["simulate_over_kernel"] = res["simulate_ns_per_step"] / res["ns_per_step"]
    res["load_average"] = list(os.getloadavg())

    # the baselines, each call between two timings of simulate (best of 5 each): the
    # machine's speed moves by up to 2x over the tens of seconds a baseline takes, so the
    # paired ratio (baseline / simulate at the same moment, median over the calls) is reported
    # beside the ratio of the best times
    pc_go, n1 = run_python_control(c, t)
    res["python_control_s"], pc, res["paired_vs_python_control"] = paired(
        pc_go, sim, 3, "python_control")
    rk_go, _ = run_rk45(c, t)
    res["solve_ivp_s"], rk, res["paired_vs_solve_ivp"] = paired(rk_go, sim, 3, "solve_ivp")
    res["speedup_paired_vs_python_control"] = float(np.median(res["paired_vs_python_control"]))
    res["speedup_paired_vs_solve_ivp"] = float(np.median(res["paired_vs_solve_ivp"]))
    res["speedup_vs_python_control"] = res["python_control_s"] / res["flexslew_s"]
    res["speedup_vs_solve_ivp"] = res["solve_ivp_s"] / res["flexslew_s"]
    res["speedup_with_energy_vs_python_control"] = (res["python_control_s"]
                                                    / res["flexslew_with_energy_s"])
    res["speedup_with_energy_vs_solve_ivp"] = res["solve_ivp_s"] / res["flexslew_with_energy_s"]
    # CPU time (all threads): the machine is shared, wall time of the short flexslew run suffers
    # most from other processes (and from BLAS threads waiting for a core)
    res["cpu_s"] = dict(CPU)
    res["speedup_cpu_vs_python_control"] = CPU["python_control"] / CPU["flexslew"]
    res["speedup_cpu_vs_solve_ivp"] = CPU["solve_ivp"] / CPU["flexslew"]

    # accuracy (ii): continuous loop by DOP853 rtol 1e-12
    t0 = time.perf_counter()
    cont = simulate_reference(c["plant"], c["controller"], mode="continuous", **kw)
    res["continuous_reference_s"] = time.perf_counter() - t0

    def errs(theta, q):
        return {"theta_rad": float(np.max(np.abs(theta - cont.theta))),
                "modal": float(np.max(np.abs(q - cont.q)))}
    errors = {"flexslew_vs_continuous": errs(r.theta, r.q),
              "python_control_vs_continuous": errs(pc.states[0], pc.states[1:n1].T),
              "solve_ivp_vs_continuous": errs(rk.y[0], rk.y[1:n1].T)}

    # accuracy (i): the same sampled loop, disturbance and D_B(t), on a short horizon
    kw_i = dict(reference=c["reference"], shaper=c["shaper"], duration=short, dt=DT,
                uncertainty=fs.Uncertainty.paper(), seed=0)
    ri = fs.simulate(c["plant"], c["controller"], **kw_i)
    t0 = time.perf_counter()
    refi = simulate_reference(c["plant"], c["controller"], mode="sampled", **kw_i)
    res["sampled_reference_s"] = time.perf_counter() - t0
    errors["flexslew_vs_sampled_dop853"] = {
        "theta_rad": float(np.max(np.abs(ri.theta - refi.theta))),
        "modal": float(np.max(np.abs(ri.q - refi.q))),
        "horizon_s": short}

    # O(dt): four sample periods against the continuous loop on the common 4 ms grid
    every_c = int(round(max(DTS) / DT))
    table = []
    for dt in DTS:
        rd = fs.simulate(c["plant"], c["controller"], **{**kw, "dt": dt})
        ev = int(round(max(DTS) / dt))
        table.append({"dt_s": dt,
                      "theta_rad": float(np.max(np.abs(rd.theta[::ev] - cont.theta[::every_c]))),
                      "modal": float(np.max(np.abs(rd.q[::ev] - cont.q[::every_c])))})
    for key in ("theta_rad", "modal"):
        slope = np.polyfit(np.log(DTS), np.log([row[key] for row in table]), 1)[0]
        errors[f"dt_slope_{key}"] = float(slope)
    errors["dt_table"] = table
    res["errors"] = errors
    res["steps"] = steps
    res["python_control_default_tolerances"] = "RK45 rtol 1e-3 atol 1e-6"
    res["load_average_end"] = list(os.getloadavg())
    return res


# --- per-step cost of each built-in controller (issue 10: no built-in slower by > 5 %) -----------
BUILTINS = {
    "pid_awc": "fs.PIDAntiWindup()",
    "vsofc_sign": "fs.VSOFC()",
    "vsofc_sc_sign": "fs.VSOFC(compensator=True)",
    "vsofc_sc_tanh": "fs.VSOFC(compensator=True, switching='tanh')",
    # not in 0.1.0 (skipped there): python-control PD + notch run as the kernel's LTI law
    "lti_pd_notch": "fs.controllers.pd_notch(fs.FlexibleSpacecraft.paper())",
}
BATCH = 32

USER_PYTHON = """
from dataclasses import dataclass
from flexslew.controllers import PythonController, register


@register
@dataclass(frozen=True)
class BenchPD(PythonController):
    kp: float = 0.675
    kd: float = 8.1
    kind = "bench_pd"

    def output(self, x, sig, b_hat, dt):
        e, ed = sig.theta_m - sig.y[0], sig.theta_m_rate - sig.y[1]
        return self.kp * e + self.kd * ed + sig.T_m, ()

    def update(self, x, sig, b_hat, u_c, T, dt):
        return x
"""


def measure_user_python(repeat: int = 3, duration: float = 5.0) -> dict:
    """ns per step of a PD written in Python (PythonController), called back from the
    compiled loop, beside the same law compiled (a static-gain LTIController), single run."""
    import flexslew as fs
    from flexslew.controllers import REGISTRY
    ns = {}
    if "bench_pd" in REGISTRY:            # defined by an earlier call in this process
        ns["BenchPD"] = REGISTRY["bench_pd"]
    else:
        exec(USER_PYTHON, ns)
    plant = fs.FlexibleSpacecraft.paper()
    steps = int(round(duration / DT))
    kw = dict(duration=duration, dt=DT)
    fs.simulate(plant, ns["BenchPD"](), **kw)
    t, _ = best(lambda: fs.simulate(plant, ns["BenchPD"](), **kw), repeat)
    return {"user_python_pd_single": t / steps * 1e9}


USER_NUMBA = """
from numba import njit


@njit
def pid_out(x, p, th, rt, rs, thm, thdm, Tm, b_hat, dt):
    return p[0] * (rs - th) + x[0] - p[2] * rt, x[0], 0.0


@njit
def pid_up(x, p, th, rt, rs, thm, thdm, Tm, b_hat, dt, uc, T):
    x[0] = x[0] + dt * (p[1] * (rs - th) + p[3] * (T - uc))
"""


def measure_user_numba(repeat: int = 7, duration: float = 20.0) -> dict:
    """Kernel ns per step of the built-in PIDAntiWindup's arithmetic written as a user's Numba
    law (NumbaController), single and batch, timed as ``measure_builtins`` times the built-ins,
    and the one-time compile (first simulate of a new pair of functions, single then batch)."""
    import flexslew as fs
    ns = {}
    exec(USER_NUMBA, ns)
    p = fs.PIDAntiWindup()
    ctl = fs.controllers.NumbaController(ns["pid_out"], ns["pid_up"],
                                         params=(p.kp, p.ki, p.kd, 1.0 / p.tracking_time),
                                         n_states=1, channels=("integral",))
    plant = fs.FlexibleSpacecraft.paper()
    t0 = time.perf_counter()
    fs.simulate(plant, ctl, duration=0.01, dt=DT)
    t1 = time.perf_counter()
    fs.simulate_batch(plant, ctl, [fs.Sample(seed=0), fs.Sample(seed=1)], duration=0.01, dt=DT)
    t2 = time.perf_counter()
    out = measure_builtins(repeat, duration, {"user_numba_pid_awc": ctl})
    out["compile_single_s"] = t1 - t0
    out["compile_batch_s"] = t2 - t1
    return out


def measure_builtins(repeat: int = 7, duration: float = 20.0, controllers=None) -> dict:
    """Kernel ns per step (single run) and per sample-step (batch of 32) of each built-in.

    The compiled ``closed_loop`` call of a ``simulate`` / ``simulate_batch`` is captured and
    timed alone (best of ``repeat``); importable by a baseline checkout (only public names and
    ``_kernels.closed_loop`` are used), so ``--baseline SRC`` measures the old code in the same
    run.
    """
    import flexslew as fs
    import flexslew._kernels as K
    from flexslew.shaping import paper_shaper

    plant = fs.FlexibleSpacecraft.paper()
    steps = int(round(duration / DT))
    kw = dict(shaper=paper_shaper(), duration=duration, dt=DT)
    samples = [fs.Sample(seed=i, uncertainty=fs.Uncertainty(frequency_scale=0.9 + 0.005 * i),
                         actuator=fs.Actuator(torque_limit=0.4 + 0.01 * i))
               for i in range(BATCH)]
    out = {}
    for name, make in (controllers or BUILTINS).items():
        try:
            ctl = eval(make, {"fs": fs}) if isinstance(make, str) else make
        except (AttributeError, ImportError):   # a controller the measured checkout lacks
            continue
        for form, run, per in (("single", lambda: fs.simulate(plant, ctl, **kw), steps),
                               ("batch", lambda: fs.simulate_batch(plant, ctl, samples, **kw),
                                steps * BATCH)):
            real = K.closed_loop
            a, k = captured_call(run)

            def kernel():
                a[-1][:] = -1
                real(*a, **k)
            kernel()
            t, _ = best(kernel, repeat)
            out[f"{name}_{form}"] = t / per * 1e9
    return out


SPLIT_LAWS = {"pid_awc": "fs.PIDAntiWindup()", "vsofc_sign": "fs.VSOFC()",
              "vsofc_sc_tanh": "fs.VSOFC(compensator=True, switching='tanh')"}


def measure_kernel_split(repeat: int = 9, duration: float = DURATION) -> dict:
    """Thread CPU ns per step (best of ``repeat``) of a single run's compiled call
    (``closed_loop``: ``_prepare``, the single loop, the energy pass), of the single loop alone
    and of the energy pass alone (``energy_series``), for three laws on the paper's shaper,
    60 s at 1 kHz (issue 13). Uses only names a baseline checkout has, so
    ``PYTHONPATH=OLD/src python benchmarks/bench_simulate.py --kernel-split`` times the old code."""
    import flexslew as fs
    import flexslew._kernels as K
    from flexslew.shaping import paper_shaper

    plant = fs.FlexibleSpacecraft.paper()
    steps = int(round(duration / DT))
    if hasattr(K, "_single_pid"):      # a baseline of one wrapper per law (before 7ba5ebc)
        loops = {K.PID: K._single_pid, K.VSOFC: K._single_vsofc}
        compiled_loop = lambda ctype, args: lambda *a: loops[ctype](*a)  # noqa: E731
    else:                              # one dispatcher, the law literal: its compiled entry
        def compiled_loop(ctype, args):
            full = (ctype,) + args[:-1] + (0, False, args[-1])
            entry = K._entry(K._single, full, (0, len(full) - 3, len(full) - 2))
            return lambda *a: entry(ctype, *a[:-1], 0, False, a[-1])

    def cpu_best(fn):
        ts = []
        for _ in range(repeat):
            t = time.thread_time()
            fn()
            ts.append(time.thread_time() - t)
        return min(ts) / steps * 1e9

    out = {}
    for name, make in SPLIT_LAWS.items():
        real = K.closed_loop
        a, k = captured_call(lambda: fs.simulate(plant, eval(make, {"fs": fs}),
                                                 shaper=paper_shaper(), duration=duration,
                                                 dt=DT))
        (dt, Phi, Q, xi0, ctype, cp, status) = (a[1], a[2], a[6], a[7], a[13], a[14], a[33])
        xi, R, r0, hold, state = K._prepare(ctype, dt, Q, xi0, cp)
        sizes = (steps, float(dt), Phi.shape[0], 2 * Phi.shape[0])
        args = (sizes, (Phi, a[3], a[4], a[5]), xi, a[8:13], cp, hold,
                (a[15], a[16], float(a[17]), float(a[18])), (*a[19:24], bool(a[24])), state,
                (*a[25:29], a[29], a[30], a[31]), status, K.no_io(2 * Phi.shape[0], steps, 1))

        def full():
            status[:] = -1
            real(*a, **k)

        run = compiled_loop(ctype, args)

        def loop():
            status[:] = -1
            run(*args[:2], xi0.copy(), *args[3:])

        def energy():
            status[:] = -1
            K.energy_series(a[31], R, r0, a[30], status)
        for part, fn in (("kernel", full), ("loop", loop), ("energy", energy)):
            fn()
            out[f"{name}_{part}"] = cpu_best(fn)
    out["load_average"] = list(os.getloadavg())
    return out


BASELINE_CHILD = r"""
import json, sys
sys.path.insert(0, {bench_dir!r})
import bench_simulate as b
print(json.dumps(b.measure_builtins({repeat}, {duration})))
"""


def measure_baseline(src: str, repeat: int, duration: float) -> dict:
    """``measure_builtins`` of the package at ``src`` (e.g. the main checkout's ``src``), in a
    fresh process with its own Numba cache directory."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, PYTHONPATH=src, NUMBA_CACHE_DIR=cache,
                   PYTHONDONTWRITEBYTECODE="1")
        code = BASELINE_CHILD.format(bench_dir=os.path.dirname(os.path.abspath(__file__)),
                                     repeat=repeat, duration=duration)
        run = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                             capture_output=True, text=True)
    return json.loads(run.stdout.splitlines()[-1])


def builtins_side_by_side(baseline: str | None, repeat: int = 7, duration: float = 20.0,
                          rounds: int = 3) -> dict:
    """This checkout's per-step costs and (with ``baseline``) the old code's, interleaved over
    ``rounds`` (best of all rounds each), so both see the same machine load."""
    new, old = {}, {}
    for _ in range(rounds):
        for d, m in ((new, measure_builtins(repeat, duration)),
                     (old, measure_baseline(baseline, repeat, duration) if baseline else {})):
            for k, v in m.items():
                d[k] = min(d.get(k, math.inf), v)
    res = {"builtin_ns_per_step": {k: v for k, v in new.items() if not k.startswith("lti_")},
           "lti_ns_per_step": {k: v for k, v in new.items() if k.startswith("lti_")},
           # simulate() as a whole (the callback dominates): compare with simulate_ns_per_step
           "user_python_ns_per_step": measure_user_python(),
           "user_numba_ns_per_step": measure_user_numba(repeat, duration)}
    if baseline:
        res["baseline_builtin_ns_per_step"] = old
        res["builtin_over_baseline"] = {k: new[k] / old[k] for k in new if k in old}
    return res


def show(res):
    from rich.console import Console
    from rich.table import Table

    con = Console()
    tb = Table(title=f"VSOFC + SC (tanh) + shaper, {DURATION:g} s at {1 / DT:g} Hz "
               f"({res['steps']} steps)")
    tb.add_column("method")
    tb.add_column("time, s", justify="right")
    tb.add_column("flexslew is x faster", justify="right")
    tb.add_column("max |theta| err, rad", justify="right")
    tb.add_column("max modal err", justify="right")
    e = res["errors"]
    tb.add_row("flexslew simulate (warm)", f"{res['flexslew_s']:.4f}", "1",
               f"{e['flexslew_vs_continuous']['theta_rad']:.2e}",
               f"{e['flexslew_vs_continuous']['modal']:.2e}")
    tb.add_row("flexslew simulate, energy read (warm)", f"{res['flexslew_with_energy_s']:.4f}",
               "", "", "")
    tb.add_row("flexslew cold (fresh cache, new process)", f"{res['flexslew_cold_s']:.2f}", "",
               "", "")
    tb.add_row("flexslew cached start (new process)", f"{res['flexslew_cached_start_s']:.2f}",
               "", "", "")
    tb.add_row("python-control input_output_response", f"{res['python_control_s']:.2f}",
               f"{res['speedup_vs_python_control']:.0f}",
               f"{e['python_control_vs_continuous']['theta_rad']:.2e}",
               f"{e['python_control_vs_continuous']['modal']:.2e}")
    tb.add_row("SciPy solve_ivp RK45, max_step 1 ms", f"{res['solve_ivp_s']:.2f}",
               f"{res['speedup_vs_solve_ivp']:.0f}",
               f"{e['solve_ivp_vs_continuous']['theta_rad']:.2e}",
               f"{e['solve_ivp_vs_continuous']['modal']:.2e}")
    con.print(tb)
    con.print("paired (each baseline call over simulate timed just before and after it, median "
              f"of {len(res['paired_vs_solve_ivp'])}): x{res['speedup_paired_vs_python_control']:.0f}"
              f" python-control, x{res['speedup_paired_vs_solve_ivp']:.0f} RK45")
    con.print(f"CPU time (all threads): flexslew {res['cpu_s']['flexslew']:.4f} s, python-control "
              f"{res['cpu_s']['python_control']:.2f} s (x{res['speedup_cpu_vs_python_control']:.0f}),"
              f" RK45 {res['cpu_s']['solve_ivp']:.2f} s (x{res['speedup_cpu_vs_solve_ivp']:.0f})")
    con.print("errors above: against the continuous loop (DOP853 rtol 1e-12, tanh, no "
              "disturbance); flexslew's is its O(dt) sample-and-hold error")
    si = e["flexslew_vs_sampled_dop853"]
    con.print(f"flexslew vs the same sampled loop, plant by DOP853 between samples "
              f"(first {si['horizon_s']:g} s only, disturbance and D_B(t) on): "
              f"theta {si['theta_rad']:.2e} rad, modal {si['modal']:.2e}")
    tk = Table(title="cost per step")
    for col in ("kernel ns/step", "energy pass" + (" (deferred)" if res["energy_deferred"]
                                                    else " (in the kernel)"),
                "bare open-loop ns/step", "kernel / bare", "kernel + energy / bare",
                "bare closed-loop ns/step", "kernel / bare closed", "simulate() ns/step"):
        tk.add_column(col, justify="right")
    tk.add_row(f"{res['ns_per_step']:.1f}", f"{res['energy_ns_per_step']:.1f}",
               f"{res['bare_ns_per_step']:.1f}",
               f"{res['kernel_over_bare']:.1f}", f"{res['kernel_with_energy_over_bare']:.1f}",
               f"{res['bare_closed_ns_per_step']:.1f}",
               f"{res['kernel_over_bare_closed']:.1f}", f"{res['simulate_ns_per_step']:.1f}")
    con.print(tk)
    con.print(f"simulate() / kernel = {res['simulate_over_kernel']:.2f} (target <= 1.5); load "
              f"average {res['load_average'][0]:.2f} at the warm timing")
    td = Table(title="sample-and-hold error against the continuous loop (4 ms grid)")
    td.add_column("dt, s", justify="right")
    td.add_column("max |theta| err, rad", justify="right")
    td.add_column("max modal err", justify="right")
    for row in e["dt_table"]:
        td.add_row(f"{row['dt_s']:g}", f"{row['theta_rad']:.3e}", f"{row['modal']:.3e}")
    td.add_row("fitted slope", f"{e['dt_slope_theta_rad']:.2f}", f"{e['dt_slope_modal']:.2f}")
    con.print(td)
    targets = [("speedup vs python-control >= 600 (issue 13)",
                res["speedup_vs_python_control"] >= 600),
               ("speedup vs RK45 >= 2000 (issue 13)", res["speedup_vs_solve_ivp"] >= 2000),
               ("paired: speedup vs python-control >= 600 (issue 13)",
                res["speedup_paired_vs_python_control"] >= 600),
               ("paired: speedup vs RK45 >= 2000 (issue 13)",
                res["speedup_paired_vs_solve_ivp"] >= 2000),
               ("kernel within 2.5x of bare arithmetic (issue 13)",
                res["kernel_over_bare"] <= 2.5),
               ("simulate() within 1.5x of its kernel (issue 13)",
                res["simulate_over_kernel"] <= 1.5),
               ("cached second start <= 1 s", res["flexslew_cached_start_s"] <= 1),
               ("sampled error <= 1e-9 rad", si["theta_rad"] <= 1e-9 and si["modal"] <= 1e-9)]
    for name, ok in targets:
        con.print(f"{'met    ' if ok else 'NOT MET'}  {name}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--short", type=float, default=5.0,
                    help="horizon of the sampled DOP853 comparison, s (default 5)")
    ap.add_argument("--repeat", type=int, default=15, help="warm repeats (best of)")
    ap.add_argument("--baseline", metavar="SRC", default=None,
                    help="also time the built-in controllers of the package at SRC (e.g. "
                         "/path/to/main/src) in the same run: builtin_over_baseline")
    ap.add_argument("--builtins-only", action="store_true",
                    help="only the per-step cost of the built-in controllers")
    ap.add_argument("--kernel-split", action="store_true",
                    help="only the thread CPU ns/step of a single run's compiled call, its loop "
                         "and its energy pass, for three laws (issue 13)")
    ap.add_argument("--no-builtins", action="store_true",
                    help="skip the per-step cost of the built-in controllers (a shorter run)")
    args = ap.parse_args(argv)
    if args.builtins_only:
        print(json.dumps(builtins_side_by_side(args.baseline), indent=2))
        return
    if args.kernel_split:
        print(json.dumps(measure_kernel_split()))
        return
    res = measure(args.short, args.repeat)
    if not args.no_builtins:
        res.update(builtins_side_by_side(args.baseline))
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        show(res)


if __name__ == "__main__":
    main()
