"""The campaign chunk's set-up outside the compiled loop (issue 13): the compiled Gaussian
draws (``_draws.gaussian_fill``) against NumPy's own ``Generator.standard_normal``, bit for bit,
and the generator's state after them."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from flexslew._draws import gaussian_fill
from flexslew.disturbance import Disturbance


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 63 - 1), n=st.integers(0, 5000),
       scale=st.sampled_from([0.1, 1.0, 3.7e-3, 0.0, 1e300, -2.5]))
def test_fill_equals_numpy(seed, n, scale):
    a, b = np.random.default_rng(seed), np.random.default_rng(seed)
    got = gaussian_fill(a, np.empty(n), scale)
    with np.errstate(over="ignore"):
        want = b.standard_normal(n) * scale
    assert np.array_equal(got, want, equal_nan=True)
    # the generator continues where NumPy's does (the sensor noise draws follow)
    assert a.bit_generator.state == b.bit_generator.state
    assert a.standard_normal() == b.standard_normal()


def test_fill_long_streams_bit_for_bit():
    """Many draws (the ziggurat's rare tail and wedge branches taken thousands of times)."""
    for seed in (0, 1, 12345, 2 ** 62 + 7):
        a, b = np.random.default_rng(seed), np.random.default_rng(seed)
        got = gaussian_fill(a, np.empty(400_000), 1.0)
        want = b.standard_normal(400_000)
        assert got.tobytes() == want.tobytes()
        assert np.max(np.abs(got)) > 4.0       # the tail was reached


@pytest.mark.parametrize("bitgen", [np.random.MT19937, np.random.Philox, np.random.SFC64])
def test_fill_other_bit_generators_fall_back(bitgen):
    a, b = np.random.Generator(bitgen(5)), np.random.Generator(bitgen(5))
    assert np.array_equal(gaussian_fill(a, np.empty(1000), 0.5), b.standard_normal(1000) * 0.5)


@pytest.mark.parametrize("hold", [None, 0.005, 1.0, 100.0])
def test_disturbance_sequence_unchanged(hold):
    """Disturbance.sequence gives NumPy's draws as before (held one sample or several)."""
    d = Disturbance(kind="gaussian", amplitude=0.1, hold=hold)
    steps, dt = 2001, 1e-3
    got = d.sequence(steps, dt, np.random.default_rng(42))
    rng = np.random.default_rng(42)
    per = 1 if hold is None else (max(steps, 1) if hold >= steps * dt else round(hold / dt))
    if per == 1:
        want = rng.standard_normal(steps) * 0.1
    else:
        want = np.repeat(rng.standard_normal(-(-steps // per)) * 0.1, per)[:steps]
    assert got.tobytes() == want.tobytes()


# --- the stacked exact ZOH (discretise.zoh_stack) against the per-plant path it replaced ----

from scipy.linalg import eig, eigh

from flexslew import FlexibleSpacecraft, SimulationError
from flexslew.discretise import ModalZOH, _block_zoh, _check_nyquist, modal_zoh, zoh_stack


def _reference_modal_zoh(plant: FlexibleSpacecraft, dt: float, forces=None):
    """The ZOH as discretise._modal_zoh computed it per plant before issue 13's stack (kept
    verbatim, on scipy.linalg's eig and eigh: the stack must equal it to RTOL_SCIPY)."""
    n1 = plant.n_modes + 1
    N = plant.n_modes
    M, C, K, b = plant.M, plant.C, plant.K, plant.b
    lam, V = eigh(K, M, driver="gvd")     # SciPy's default for this problem, named: the stack
    order = np.argsort(lam)                # makes the same LAPACK call (dsygvd)
    V = V[:, order]
    V[:, 0] = 0.0
    V[0, 0] = 1.0 / np.sqrt(plant.J)       # exact rigid mode: theta = 1/sqrt(J), q = 0
    Lam = np.diag(V.T @ K @ V)[1:]
    _check_nyquist(np.sqrt(np.clip(Lam, 0.0, None)), dt)   # the unconstrained frequencies
    Ve = V[:, 1:]
    Ce = Ve.T @ C @ Ve
    be = Ve.T @ b
    b0 = V[:, 0] @ b
    nb = N + 1
    Phi = np.zeros((nb, 4))
    Gam = np.zeros(2 * nb)
    T = np.zeros((2 * n1, 2 * nb))
    # rigid block: eta0'' = b0 u
    Phi[0] = [1.0, dt, 0.0, 1.0]
    Gam[0:2] = [b0 * dt * dt / 2.0, b0 * dt]
    m = 0 if forces is None else forces.shape[1]
    Gx = np.zeros((2 * nb, m))
    for a in range(m):                    # each extra input: the same formulas as b's
        f0 = V[:, 0] @ forces[:, a]
        Gx[0:2, a] = [f0 * dt * dt / 2.0, f0 * dt]
    T[:n1, 0] = V[:, 0]
    T[n1:, 1] = V[:, 0]
    if N:
        Ae = np.zeros((2 * N, 2 * N))
        Ae[:N, N:] = np.eye(N)
        Ae[N:, :N] = -np.diag(Lam)
        Ae[N:, N:] = -Ce
        Be = np.concatenate([np.zeros(N), be])
        ev, W = eig(Ae)
        pos = np.flatnonzero(ev.imag > 0)
        if pos.size != N:
            raise SimulationError("the plant has an overdamped elastic mode: flexslew needs "
                                  "underdamped modes (damping < 1 in every mode)")
        pos = pos[np.argsort(ev[pos].imag)]
        Te = np.zeros((2 * N, 2 * N))
        for j, p in enumerate(pos):
            wv = W[:, p]
            wv = wv / wv[np.argmax(np.abs(wv))]      # fix the complex phase for a tidy basis
            Te[:, 2 * j] = wv.real
            Te[:, 2 * j + 1] = wv.imag
        g = np.linalg.solve(Te, Be)
        for j, p in enumerate(pos):
            Phi[j + 1], Gam[2 + 2 * j:4 + 2 * j] = _block_zoh(ev[p].real, ev[p].imag,
                                                             g[2 * j:2 * j + 2], dt)
        for a in range(m):
            gx = np.linalg.solve(Te, np.concatenate([np.zeros(N), Ve.T @ forces[:, a]]))
            for j, p in enumerate(pos):
                Gx[2 + 2 * j:4 + 2 * j, a] = _block_zoh(ev[p].real, ev[p].imag,
                                                        gx[2 * j:2 * j + 2], dt)[1]
        T[:n1, 2:] = Ve @ Te[:N, :]
        T[n1:, 2:] = Ve @ Te[N:, :]
    Cth = T[0].copy()
    Crt = T[n1].copy()
    Tq, Tqd = T[1:n1], T[n1 + 1:]
    Q = Tqd.T @ Tqd + Tq.T @ plant.K_qq @ Tq
    Q = 0.5 * (Q + Q.T)
    z = ModalZOH(dt=dt, Phi=Phi, Gam=Gam, T=T, Cth=Cth, Crt=Crt, Q=Q)
    return z if forces is None else (z, Gx)



def _same(a, b):
    return a.shape == b.shape and a.tobytes() == b.tobytes()


#: against the per-plant SciPy path: the stack makes the same LAPACK calls as scipy.linalg's
#: eig/eigh and matched them bit for bit when it landed, but a SciPy release may change how
#: they call LAPACK (workspace sizes, drivers), which moves the last bits of an eigenvector and
#: not the ZOH. So: to 1e-10 of each array's largest entry (a wrong formula is off by O(1)).
#: Bit for bit is kept where both sides are flexslew's own: a stack's rows = modal_zoh per plant.
RTOL_SCIPY = 1e-10


def _close(a, b):
    return a.shape == b.shape and np.max(np.abs(a - b), initial=0.0) <= RTOL_SCIPY * max(
        np.max(np.abs(b), initial=0.0), 1e-300)


def _assert_zoh_equal(z, r, same=_close):
    for f in ("Phi", "Gam", "T", "Cth", "Crt", "Q"):
        assert same(getattr(z, f), getattr(r, f)), f


def _stack(plants, dt, forces=None, strided=False):
    M = np.stack([p.M for p in plants])
    C = np.stack([p.C for p in plants])
    K = np.stack([p.K for p in plants])
    Kqq = np.stack([p.K_qq for p in plants])
    J = np.array([p.J for p in plants])
    if strided:       # every other slice of a stack twice as long: non-contiguous inputs
        M, C, K, Kqq = (np.repeat(a, 2, axis=0)[::2] for a in (M, C, K, Kqq))
        J = np.repeat(J, 2)[::2]
    return zoh_stack(M, C, K, Kqq, J, dt, forces)


def _random_plants(seed, B, n=5, nominal=None):
    rng = np.random.default_rng(seed)
    P = FlexibleSpacecraft.paper(n) if nominal is None else nominal
    return [P.perturbed(frequency_scale=1 + 0.1 * rng.standard_normal(P.n_modes),
                        damping=P.damping * (0.2 + 2 * rng.random(P.n_modes)),
                        J_scale=1 + 0.05 * rng.standard_normal(),
                        coupling_scale=1 + 0.1 * rng.standard_normal(P.n_modes))
            for _ in range(B)]


PLANTS = {
    "paper5": FlexibleSpacecraft.paper(),
    "paper1": FlexibleSpacecraft.paper(1),
    "undamped": FlexibleSpacecraft(10.0, [1.2, 0.4], [2.0, 9.0], 0.0),
    "heavily_damped": FlexibleSpacecraft(5.0, [0.9], [4.0], 0.6),
    "zero_coupling": FlexibleSpacecraft(10.0, [1.2, 0.0], [2.0, 9.0], 0.01),
    "rigid": FlexibleSpacecraft(10.0, []),
    "matrices": FlexibleSpacecraft(8.0, [1.0, 0.3], M_qq=[[1.0, 0.1], [0.1, 1.0]],
                                   C_qq=[[0.02, 0.0], [0.0, 0.05]],
                                   K_qq=[[10.0, 1.0], [1.0, 80.0]]),
}


@pytest.mark.parametrize("name", PLANTS)
@pytest.mark.parametrize("dt", [1e-3, 7e-3, 1e-7])
def test_modal_zoh_equals_the_per_plant_path(name, dt):
    """modal_zoh (now a stack of one) = the per-plant code it replaced, to RTOL_SCIPY (dt =
    1e-7: |lambda dt| below SERIES_BELOW, the series branch of _block_zoh)."""
    p = PLANTS[name]
    _assert_zoh_equal(modal_zoh(p, dt), _reference_modal_zoh(p, dt))


@pytest.mark.parametrize("B", [1, 7, 32])
@pytest.mark.parametrize("strided", [False, True])
def test_stack_rows_equal_the_per_plant_path(B, strided):
    plants = _random_plants(B, B)
    st = _stack(plants, 1e-3, strided=strided)
    for j, p in enumerate(plants):
        r = _reference_modal_zoh(p, 1e-3)
        one = modal_zoh(p, 1e-3)
        for f in ("Phi", "Gam", "T", "Cth", "Crt", "Q"):
            assert _same(st[f][j], getattr(one, f)), (j, f)      # a row = its single plant
            assert _close(st[f][j], getattr(r, f)), (j, f)


def test_stack_with_input_forces():
    """The extra input columns (active damping's patches) as the per-plant path gives them."""
    plants = _random_plants(3, 5)
    F = np.random.default_rng(0).standard_normal((6, 3))
    F[0] = 0.0
    st = _stack(plants, 1e-3, forces=F)
    for j, p in enumerate(plants):
        _, Gx = _reference_modal_zoh(p, 1e-3, F)
        assert _close(st["Gx"][j], Gx)
        assert _same(st["Gx"][j], _stack([p], 1e-3, forces=F)["Gx"][0])


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(1, 5),
       dt=st.sampled_from([1e-3, 2e-3, 1e-4, 5e-3]))
def test_stack_equals_per_plant_path_over_plants(seed, n, dt):
    plants = _random_plants(seed, 4, n)
    st = _stack(plants, dt)
    for j, p in enumerate(plants):
        r = _reference_modal_zoh(p, dt)
        one = modal_zoh(p, dt)
        for f in ("Phi", "Gam", "T", "Cth", "Crt", "Q"):
            assert _same(st[f][j], getattr(one, f)), (j, f)
            assert _close(st[f][j], getattr(r, f)), (j, f)


def test_stack_errors_as_the_per_plant_path():
    """Nyquist and overdamped plants: the same SimulationError text."""
    for p, dt in ((FlexibleSpacecraft.paper(), 0.05),
                  (FlexibleSpacecraft(5.0, [0.9], M_qq=[[1.0]], C_qq=[[10.0]], K_qq=[[4.0]]),
                   1e-3)):
        with pytest.raises(SimulationError) as want:
            _reference_modal_zoh(p, dt)
        with pytest.raises(SimulationError) as got:
            modal_zoh(p, dt)
        assert str(got.value) == str(want.value)


# --- a batch's true plants as data (uncertainty.true_plant_stack) ---------------------------

from flexslew import Uncertainty
from flexslew._cache import plant_key
from flexslew.discretise import cached_zoh_data, cached_zoh_stack
from flexslew.uncertainty import true_plant_stack


def _uncertainties(seed, B, n):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(B):
        if k % 5 == 3:
            out.append(Uncertainty(input_gain_amplitude=0.5))         # the nominal plant
        elif k % 5 == 4:      # one multiplier for all modes
            out.append(Uncertainty(frequency_scale=float(1 + 0.1 * rng.standard_normal()),
                                   damping_scale=2.0, coupling_scale=0.9))
        else:
            out.append(Uncertainty(
                frequency_scale=tuple(1 + 0.1 * rng.standard_normal(n)),
                damping_scale=tuple(0.2 + 2 * rng.random(n)),
                J_scale=float(1 + 0.05 * rng.standard_normal()),
                coupling_scale=tuple(1 + 0.1 * rng.standard_normal(n))))
    return out


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(1, 5), B=st.integers(2, 12))
def test_true_plant_stack_holds_the_true_plants_values(seed, n, B):
    """Each row: the matrices and the cache key of ``u.true_plant(nominal)``, bit for bit."""
    P = FlexibleSpacecraft.paper(n)
    us = _uncertainties(seed, B, n)
    data = true_plant_stack(P, us)
    assert data is not None
    for j, u in enumerate(us):
        p = u.true_plant(P)
        for f in ("M", "C", "K", "K_qq"):
            assert _same(data[f][j], getattr(p, f)), (j, f)
        assert data["J"][j] == p.J
        assert data["keys"][j] == plant_key(p)


def test_true_plant_stack_defers_doubtful_plants():
    """A sample the constructor refuses (or might): None, so that true_plant raises its error."""
    P = FlexibleSpacecraft.paper(2)
    good = Uncertainty(frequency_scale=1.1)
    for bad in (Uncertainty(damping_scale=300.0),              # damping >= 1
                Uncertainty(coupling_scale=3.0),                # M not positive definite
                Uncertainty(frequency_scale=(1.0, 1.0, 1.0))):  # 3 entries for 2 modes
        assert true_plant_stack(P, [good, bad]) is None
        with pytest.raises(SimulationError):
            bad.true_plant(P)
    matrices = PLANTS["matrices"]           # not modal data: perturbed() refuses it
    assert true_plant_stack(matrices, [good, good]) is None
    assert true_plant_stack(matrices, [Uncertainty(), Uncertainty()]) is not None


def test_cached_zoh_data_equals_per_plant_zoh_and_shares_equal_plants():
    P = FlexibleSpacecraft.paper()
    us = _uncertainties(11, 9, 5)
    data = true_plant_stack(P, us)
    zs = cached_zoh_data(data["keys"], lambda js: tuple(data[f][js] for f in
                                                        ("M", "C", "K", "K_qq", "J")),
                         1e-3, lambda: pytest.fail("the stack should not fail"))
    for u, z in zip(us, zs):
        _assert_zoh_equal(z, modal_zoh(u.true_plant(P), 1e-3), same=_same)
        _assert_zoh_equal(z, _reference_modal_zoh(u.true_plant(P), 1e-3))
    assert zs[3] is zs[8]                   # both the nominal plant: one object


def test_cached_zoh_stack_error_is_the_first_failing_plant():
    """A batch with plants too fast for dt: the error cached_modal_zoh gives the first."""
    slow = FlexibleSpacecraft(10.0, [1.0], [3.0], 0.01)
    fast = [FlexibleSpacecraft(10.0, [1.0], [w], 0.01) for w in (5000.0, 9000.0)]
    with pytest.raises(SimulationError) as want:
        modal_zoh(fast[0], 1e-3)
    with pytest.raises(SimulationError) as got:
        cached_zoh_stack([slow, fast[0], slow, fast[1]], 1e-3)
    assert str(got.value) == str(want.value)


def test_batch_rows_equal_simulate_with_dispersed_plants():
    """The whole set-up together (plants as data, the stacked ZOH, the compiled draws): each
    row of a batch = simulate() of its sample alone, bit for bit (metrics)."""
    import math

    from flexslew import Actuator, Disturbance, Sample, Sensors, VSOFC, simulate, simulate_batch

    P = FlexibleSpacecraft.paper()
    us = _uncertainties(5, 7, 5)
    samples = [Sample(seed=10 + j, uncertainty=u, disturbance=Disturbance.paper(),
                      sensors=Sensors(theta_noise=1e-5, rate_noise=1e-5) if j % 2 else Sensors(),
                      actuator=Actuator(torque_limit=0.5))
               for j, u in enumerate(us)]
    c = VSOFC(compensator=True, switching="tanh")
    kw = dict(duration=3.0, dt=1e-3)
    batch = simulate_batch(P, c, samples, **kw)
    assert np.all(batch.status == -1)
    for i, s in enumerate(samples):
        m = simulate(P, c, uncertainty=s.uncertainty, actuator=s.actuator, sensors=s.sensors,
                     disturbance=s.disturbance, seed=s.seed, **kw).metrics()
        row = batch.row(i)
        for key in m:
            assert row[key] == m[key] or (math.isnan(row[key]) and math.isnan(m[key])), key


def test_gaussian_columns_equal_numpy_per_sample():
    """The batch's draws straight into the time-major array: column j = sample j's stream,
    for groups of 8, a partial group, non-adjacent columns and another bit generator."""
    from flexslew._draws import gaussian_columns

    S, B = 3001, 19
    seeds = [7 * j + 1 for j in range(B)]
    rngs = [np.random.default_rng(s) for s in seeds]
    rngs[5] = np.random.Generator(np.random.MT19937(5))
    scales = [0.1 * (j + 1) for j in range(B)]
    cols = [j for j in range(B) if j not in (2, 11)]
    out = np.full((S, B), -7.0)
    gaussian_columns(rngs, scales, out, cols)
    for j in range(B):
        if j in cols:
            ref = (np.random.Generator(np.random.MT19937(5)) if j == 5
                   else np.random.default_rng(seeds[j]))
            assert out[:, j].tobytes() == (ref.standard_normal(S) * scales[j]).tobytes(), j
            assert rngs[j].random() == ref.random()       # the stream continues as NumPy's
        else:
            assert (out[:, j] == -7.0).all()
    one = np.empty((S, 1))                  # a single run's column: the array itself
    gaussian_columns([np.random.default_rng(3)], [0.5], one, [0])
    assert one[:, 0].tobytes() == (np.random.default_rng(3).standard_normal(S) * 0.5).tobytes()


def test_batch_with_an_overflowing_draw_raises_the_single_runs_error():
    """A Gaussian amplitude whose draws overflow (1e308 N m): the batch raises the error its
    single run raises, wherever the sample stands among held and drawn disturbances (the drawn
    columns are checked together, the error given in the samples' order)."""
    from flexslew import Disturbance, PIDAntiWindup, Sample, simulate, simulate_batch

    P = FlexibleSpacecraft.paper(2)
    bad = Disturbance(kind="gaussian", amplitude=1e308)
    held = Disturbance(kind="gaussian", amplitude=0.05, hold=0.01)
    with pytest.raises(SimulationError) as want:
        simulate(P, PIDAntiWindup(), disturbance=bad, seed=2, duration=0.5)
    assert "overflows" in str(want.value)
    for order in ([Disturbance.paper(), bad, held], [held, Disturbance.paper(), bad], [bad]):
        samples = [Sample(seed=2 + j, disturbance=d) for j, d in enumerate(order)]
        with pytest.raises(SimulationError) as got:
            simulate_batch(P, PIDAntiWindup(), samples, duration=0.5)
        assert str(got.value) == str(want.value)


def test_batch_with_mixed_disturbances_equals_simulate():
    """Gaussian held one sample (drawn into the column), held longer, sinusoid, none, with
    sensor noise after the disturbance from the same generator: rows = single runs."""
    import math

    from flexslew import Disturbance, PIDAntiWindup, Sample, Sensors, simulate, simulate_batch

    P = FlexibleSpacecraft.paper(2)
    dists = [Disturbance.paper(), Disturbance(kind="gaussian", amplitude=0.05, hold=0.01),
             Disturbance(kind="sinusoid", amplitude=0.02, frequency=3.0), Disturbance(),
             Disturbance.paper(), Disturbance(kind="gaussian", amplitude=0.2)]
    samples = [Sample(seed=3 + j, disturbance=d,
                      sensors=Sensors(theta_noise=1e-5) if j % 2 else Sensors())
               for j, d in enumerate(dists)]
    c = PIDAntiWindup()
    kw = dict(duration=2.0, dt=1e-3)
    batch = simulate_batch(P, c, samples, **kw)
    for i, s in enumerate(samples):
        m = simulate(P, c, disturbance=s.disturbance, sensors=s.sensors, seed=s.seed,
                     **kw).metrics()
        row = batch.row(i)
        for key in m:
            assert row[key] == m[key] or (math.isnan(row[key]) and math.isnan(m[key])), key
