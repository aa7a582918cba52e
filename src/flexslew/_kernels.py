"""Compiled loops (Numba, cached on disk). Plain arrays in, plain arrays out; no Python objects.

Layout: samples along the LAST axis (struct of arrays), so the per-step work over a batch runs
over contiguous memory. A single simulation is a batch of one.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, objmode, typeof, types
from numba.core import ir
from numba.core.compiler import CompilerBase, DefaultPassBuilder
from numba.core.compiler_machinery import FunctionPass, register_pass
from numba.core.ir_utils import build_definitions
from numba.core.untyped_passes import IRProcessing

try:                    # the type fingerprint Numba's dispatcher caches types on (C, private)
    from numba._dispatcher import compute_fingerprint as _fingerprint
except ImportError:     # pragma: no cover (a Numba without it: typeof, ~0.4 ms a call)
    _fingerprint = None

from flexslew._numba_cache import lock_index_writes

lock_index_writes()     # this file's cache index updates atomic between processes

# controller codes
PID = 0
VSOFC = 1
LTI = 2
PYTHON = 3
STA = 4
NUMBA = 5

# VSOFC switching functions (cp[8]; controllers/vsofc.py)
SW_SIGN = 0
SW_TANH = 1
SW_SAT = 2

#: first slot of the LTI controller's matrices in its parameter array (controllers/lti.py)
LTI_HEAD = 16


@njit(cache=True, nogil=True)
def lti_states(Phi, Gam, u):
    """x[k+1] = Phi x[k] + Gam u[k], x[0] = 0; returns x of shape (len(u), n)."""
    n = Phi.shape[0]
    m = u.shape[0]
    x = np.zeros((m, n))
    for k in range(m - 1):
        for i in range(n):
            acc = Gam[i] * u[k]
            for j in range(n):
                acc += Phi[i, j] * x[k, j]
            x[k + 1, i] = acc
    return x


@njit(cache=True, nogil=True)
def modal_to_physical(xi, Tt):
    """``x[k] = Tt^T xi[k]`` for recorded modal states ``xi`` (m, nx); ``Tt`` is (nx, n)."""
    m = xi.shape[0]
    nx, n = Tt.shape
    x = np.zeros((m, n))
    for k in range(m):
        for j in range(nx):
            xj = xi[k, j]
            for i in range(n):          # independent sums over i: no serial chain
                x[k, i] += Tt[j, i] * xj
    return x


#: rows per block of the time-vectorised energy pass (the block, 12 x 128 doubles for the
#: paper's plant, and its sums stay in the L1 cache; 256 measured 10 % slower, issue 13)
EBLOCK = 128


@njit(cache=True, nogil=True)
def energy_series(out_xi, R, r0, out_E, status):
    """``out_E[k] = |R xi_k|^2`` for the recorded states of run 0, in time blocks.

    Every ``E_k`` is summed in the batch kernel's order (``y_r`` over ``j >= r`` ascending, then
    ``E`` over ``r`` ascending), so it equals the batch value bit for bit. Marks divergence at the
    first non-finite ``E`` if that comes before the loop's own stop. ``out_xi`` (m, n, 1) and
    ``out_E`` (m, 1) are C-contiguous (engine._run): read and written through flat views.
    """
    m = out_xi.shape[0]
    n = R.shape[0]
    last = m if status[0] < 0 else status[0]
    y = np.empty(EBLOCK)
    Eb = np.empty(EBLOCK)
    xb = np.empty((n, EBLOCK))
    xf = xb.reshape(n * EBLOCK)
    ox = out_xi.reshape(out_xi.size)
    oE = out_E.reshape(out_E.size)
    for k0 in range(0, last, EBLOCK):
        mb = min(EBLOCK, last - k0)
        for i in range(mb):
            o = (k0 + i) * n
            for j in range(n):
                xf[j * EBLOCK + i] = ox[o + j]
        for i in range(mb):
            Eb[i] = 0.0
        for r in range(r0, n):
            for i in range(mb):
                y[i] = 0.0
            for j in range(r, n):
                c = R[r, j, 0]
                xj = xb[j]
                for i in range(mb):
                    y[i] += c * xj[i]
            for i in range(mb):
                Eb[i] += y[i] * y[i]
        for i in range(mb):
            oE[k0 + i] = Eb[i]
        if status[0] < 0:
            for i in range(mb):
                if not math.isfinite(Eb[i]):
                    status[0] = k0 + i
                    break


def energy_bounded(out_xi, R, r0, status) -> bool:
    """Whether no ``E_k = |R xi_k|^2`` of run 0's recorded states (up to the loop's stop) can be
    non-finite, so that the energy pass may wait until ``E`` is read (``engine.simulate``)
    without moving the sample at which a run is marked diverged: true when
    ``sum_r (sum_j |R_rj|)^2 * max_k,i |xi_k,i|^2 <= 1e300``, which bounds every ``E_k`` (each
    ``|y_r| <= sum_j |R_rj| max_i |xi_i|``; the margin to the largest double, 1.8e308, covers
    any rounding). A NaN state makes the maximum NaN, an infinite one inf: false. (Plain
    NumPy, a maximum and a minimum over the states, 0.2 ms for the paper's 60 s run: nothing
    to compile, no BLAS threads.)"""
    last = out_xi.shape[0] if status[0] < 0 else int(status[0])
    if last == 0:
        return True
    v = out_xi[:last].reshape(-1)
    m = max(float(v.max()), -float(v.min()))
    rows = np.abs(np.triu(R[r0:, :, 0], r0)).sum(axis=1)
    return bool(float(rows @ rows) * m * m <= 1e300)


def energy_of(out_xi, Q):
    """The energy series ``E_k = xi_k^T Q xi_k`` of run 0's recorded states ``out_xi``
    (m, n, 1) with ``Q`` (n, n, 1): :func:`energy_series`, as the single-run kernel computes it
    (the same factor, :func:`energy_factor`): bit for bit the series ``closed_loop`` fills."""
    R, r0 = energy_factor(Q)
    E = np.empty((out_xi.shape[0], 1))
    energy_series(out_xi, R, r0, E, np.full(1, -1, dtype=np.int64))
    return E[:, 0]


def energy_factor(Q):
    """``R`` (n, n, B) with ``Q = R^T R`` per run (Cholesky) and ``r0``, its first row in use:
    the rows of ``R`` stay zero along the null directions of ``Q`` (the rigid mode) and are
    skipped."""
    n, B = Q.shape[0], Q.shape[2]
    R = np.zeros((n, n, B))
    for s in range(B):
        _gram_factor(Q[:, :, s], R[:, :, s])
    used = np.flatnonzero(np.any(np.diagonal(R) != 0.0, axis=0))
    return R, (int(used[0]) if used.size else n)


@njit(cache=True, nogil=True)
def _gram_factor(Q, R):
    """Upper-triangular ``R`` with ``R^T R = Q`` for symmetric positive semi-definite ``Q``.

    Cholesky that leaves a row of ``R`` zero where the pivot vanishes (the rigid-body rows of the
    energy form, which carry no elastic energy).
    """
    n = Q.shape[0]
    scale = 0.0
    for i in range(n):
        scale = max(scale, abs(Q[i, i]))
    tiny = 1e-14 * scale
    for i in range(n):
        d = Q[i, i]
        for k in range(i):
            d -= R[k, i] * R[k, i]
        if d <= tiny:
            continue
        piv = math.sqrt(d)
        R[i, i] = piv
        for j in range(i + 1, n):
            v = Q[i, j]
            for k in range(i):
                v -= R[k, i] * R[k, j]
            R[i, j] = v / piv


@njit(cache=True, nogil=True)
def hold_coefficients(a, dt):
    """``(exp(-a dt), (1 - exp(-a dt)) / a)``: ``x' = -a x + v`` over one sample, ``v`` held.

    The second coefficient as ``dt * phi(a dt)``, ``phi(h) = -expm1(-h) / h`` (``phi(0) = 1``):
    correctly rounded for every ``a > 0``, and exactly ``dt`` in the limit ``a -> 0``, where
    ``(1 - exp(-a dt)) / a`` cancels to 0 (``a dt`` below 1.1e-16) and loses ``log10(1 / (a dt))``
    digits before that.
    """
    h = a * dt
    phi = 1.0 if h == 0.0 else -math.expm1(-h) / h
    return math.exp(-h), dt * phi


# --- Python controllers: the compiled loop calls back into Python (the GIL is taken) --------
#: the Python controllers being run, by slot (``cp[0]``): one slot per closed_loop call, so
#: concurrent runs (threads) do not share state
PY_RUNS = {}


def _py_output_cb(slot, s, y_th, y_rt, rs, thm, thdm, Tm):
    return PY_RUNS[slot].output(s, y_th, y_rt, rs, thm, thdm, Tm)


def _py_update_cb(slot, s, uc, T):
    PY_RUNS[slot].update(s, uc, T)


@njit(cache=True)            # the callback holds the GIL: no nogil here
def _py_output(slot, s, y_th, y_rt, rs, thm, thdm, Tm):
    """``u_c`` from the Python controller of ``slot``, sample ``s`` (the callback writes the
    recorded channels into the run's channel array itself: engine._PythonRun)."""
    with objmode(uc="float64"):
        uc = _py_output_cb(slot, s, y_th, y_rt, rs, thm, thdm, Tm)
    return uc


@njit(cache=True)            # the callback holds the GIL: no nogil here
def _py_update(slot, s, uc, T):
    """Advance the Python controller of ``slot``, sample ``s``, given the applied torque."""
    with objmode():
        _py_update_cb(slot, s, uc, T)


@njit(cache=True, nogil=True)
def _params(cp):
    """The controller parameters of ``cp`` as scalars (layout: controllers/*.as_array)."""
    return (cp[0], cp[1], cp[2], cp[3], cp[4], cp[5], cp[6], cp[7], int(cp[8]), cp[9],
            cp[10] > 0.5, cp[11], cp[13], cp[14], cp[15])


# --- the formulas, each written once: both loop forms call these -------------------------------
# They are inlined into the loops (``inline="always"``, so no call cost) and live in this file:
# Numba's disk cache keys a function on its own file only, and an inlined callee edited in
# another file would be served stale (docs/develop.md, "Numba cache").


# --- tanh without a call into the C library --------------------------------------------------
# The VSOFC's tanh(beta z) sits on the loop's chain of dependent operations (torque -> plant
# step -> theta -> law -> torque): its latency is paid every step. glibc's tanh (expm1 and a
# division inside the boundary layer) cost 25-30 ns a step there; this one, inlined, ~3 ns
# (benchmarks/README.md, "The kernel's own tanh"). Three branches on a = |x|:
# - a < 1/16 (where the paper's law spends its slew): the Taylor series of tanh, to a^13, or
#   to a^5 below 2^-10; no table, no division;
# - a < 19.1: the addition formula, a = b + r, b = j/16 (j = floor(16 a)), 0 <= r < 1/16 exact
#   (Sterbenz), tanh a = T + t S / (1 + T t), T = tanh b, S = sech^2 b from the table below
#   (the correctly rounded values), t = tanh r by the series; all terms >= 0, no cancellation;
# - beyond 19.1 the exact value rounds to 1.
# Against mpmath (tests/test_tanh.py): within 1.52 ulp measured, 2.25 ulp bound (the test's
# docstring); odd; |tanh| <= 1; non-decreasing up to one ulp.
_TANH_TABLE = np.array([  # tanh(j/16), sech(j/16)^2, j = 0..305, interleaved
    0.0, 1.0, 0.062418746747512514, 0.9961039000544699,
    0.12435300177159621, 0.9845363309503934, 0.1853331999081395, 0.9656516050118096,
    0.24491866240370913, 0.940014848806378, 0.3027097293321085, 0.9083668197676816,
    0.35835739835078595, 0.8715799750472562, 0.41157005567402244, 0.830610089272482,
    0.46211715726000974, 0.7864477329659274, 0.5098299737352566, 0.7400733978811076,
    0.5545997223493823, 0.692419147969988, 0.5963735554792423, 0.644338582325047,
    0.6351489523872873, 0.5965858082813315, 0.6709670742068736, 0.5498031853302677,
    0.703905603936621, 0.5045169007466208, 0.7340715196043415, 0.4611390041057729,
    0.7615941559557649, 0.4199743416140261, 0.7866188121086977, 0.38123084443670147,
    0.809301070201781, 0.3450317777702519, 0.8298019099859595, 0.31142879018365355,
    0.8482836399575129, 0.28041486618043265, 0.8649066177207418, 0.25193654262286663,
    0.8798266996519848, 0.2259049785794962, 0.8931933404003515, 0.20220565666446175,
    0.9051482536448664, 0.18070663892364852, 0.9158245441687624, 0.16126540429807873,
    0.925346225311741, 0.1437343633013125, 0.9338280432225917, 0.12796518569106533,
    0.9413755384972874, 0.11381209551894224, 0.9480852856044063, 0.10113429122041134,
    0.9540452601799487, 0.08979764152817386, 0.9593352933146825, 0.0796757950008321,
    0.9640275800758169, 0.07065082485316447, 0.9681872165763705, 0.0626135136581001,
    0.971872745913509, 0.05546336575053588, 0.9751366982936284, 0.04910841964100121,
    0.9780261147388136, 0.04346491888890094, 0.9805830470370519, 0.03845688786353093,
    0.982845029172576, 0.03401564863075817, 0.9848455174642784, 0.03007930673051775,
    0.9866142981514303, 0.02659222668316062, 0.9881778622875124, 0.02350451248488216,
    0.9895597486128832, 0.020771503925207394, 0.9907808556412516, 0.01835329609478939,
    0.9918597245682077, 0.01621428677947907, 0.9928127948371598, 0.014322754407627604,
    0.9936546343150297, 0.012650467704264758, 0.994398146065758, 0.011172327100983311,
    0.9950547536867305, 0.00986603716544019, 0.9956345671093096, 0.008711808777057602,
    0.996146530673345, 0.007692089427458431, 0.9965985551771295, 0.006791319818858118,
    0.996997635486526, 0.0059957148342761986, 0.9973499551655737, 0.005293066931228174,
    0.997660979469889, 0.0046725700431817785, 0.9979355379264904, 0.004124662143366318,
    0.9981778976111987, 0.003640884720487306, 0.9983918281287415, 0.003213757525749435,
    0.9985806592017988, 0.0028366670681009144, 0.9987473316837812, 0.0025037674545272223,
    0.9988944427261528, 0.0022098922908086417, 0.9990242857544355, 0.0019504764728400662,
    0.9991388858373508, 0.0017214868076973445, 0.9992400309704963, 0.0015193605060816531,
    0.999329299739067, 0.001340950683025897, 0.9994080857729738, 0.001183478091600152,
    0.9994776193618086, 0.0010444883948517204, 0.9995389865560137, 0.0009218143545770228,
    0.9995931460438896, 0.0008135423820792234, 0.9996409440613064, 0.0007179829562199984,
    0.9996831275617949, 0.0006336444682680097, 0.9997203558487053, 0.0005592101017379631,
    0.9997532108480275, 0.0004935173990593956, 0.9997822061799468, 0.0004355402059581644,
    0.9998077951690011, 0.00038437271930083646, 0.9998303779165528, 0.0003392153952431301,
    0.9998503075449787, 0.00029936250221135465, 0.9998678957102907, 0.00026419112787523204,
    0.9998834174686777, 0.00023315147115794506, 0.9998971155725156, 0.0002057582697634171,
    0.9999092042625951, 0.0001815832309438067, 0.9999198726155416, 0.00016024834851908882,
    0.9999292874985165, 0.0001414200027091112, 0.9999375961772121, 0.0001248037513387675,
    0.9999449286177708, 0.00011013973160119325, 0.9999513995185134, 9.719860096631767e-05,
    0.9999571101031581, 8.57779541404047e-05, 0.9999621497035079, 7.569916033920483e-05,
    0.9999665971563038, 6.680457164241374e-05, 0.999970522036051, 5.8955058947621145e-05,
    0.9999739857430671, 5.2027837124340355e-05, 0.9999770424637459, 4.591454545985054e-05,
    0.9999797400180382, 4.0519553456626594e-05, 0.9999821206073904, 3.575846554651658e-05,
    0.9999842214748275, 3.155680138312352e-05, 0.9999860754874997, 2.7848831108505105e-05,
    0.9999877116507956, 2.4576547405332702e-05, 0.9999891555620599, 2.1688758278230475e-05,
    0.9999904298110103, 1.9140286391043174e-05, 0.9999915543331107, 1.6891262449350485e-05,
    0.9999925467214317, 1.4906501585384827e-05, 0.9999934225018691, 1.3154952998360329e-05,
    0.9999941953760296, 1.160921424718495e-05, 0.9999948774355785, 1.024510260236844e-05,
    0.9999954793514042, 9.04127675535057e-06, 0.999996010540557, 7.97890297032158e-06,
    0.9999964793135733, 7.0413604581370274e-06, 0.9999968930044908, 6.213981364958954e-06,
    0.9999972580855863, 5.483821309336726e-06, 0.999997580268633, 4.839456879009783e-06,
    0.9999978645942599, 4.270806920218913e-06, 0.9999981155108122, 3.7689748243290456e-06,
    0.9999983369439447, 3.3261093449010853e-06, 0.9999985323580389, 2.9352817681287067e-06,
    0.9999987048104035, 2.590377515303616e-06, 0.999998856999106, 2.286000481683854e-06,
    0.9999989913051835, 2.017388615340574e-06, 0.9999991098298961, 1.7803394153617873e-06,
    0.9999992144275994, 1.5711441839441802e-06, 0.9999993067347578, 1.3865300038312268e-06,
    0.9999993881955461, 1.2236085333978092e-06, 0.9999994600844451, 1.0798308183275142e-06,
    0.99999952352618, 9.529474129460708e-07, 0.999999579513318, 8.40973187334602e-07,
    0.9999996289217963, 7.421562696482993e-07, 0.9999996725246275, 6.549506377560683e-07,
    0.9999997110039925, 5.779919314063011e-07, 0.9999997449619142, 5.100761065060752e-07,
    0.9999997749296758, 4.5014059756372915e-07, 0.9999998013761335, 3.972476935833651e-07,
    0.999999824715051, 3.5056986732811604e-07, 0.9999998453115738, 3.0937682842864236e-07,
    0.9999998634879418, 2.7302409778230944e-07, 0.9999998795285305, 2.4094292448870837e-07,
    0.9999998936843005, 2.1263138757092037e-07, 0.999999906176724, 1.8764654326776204e-07,
    0.999999917201249, 1.6559749504014006e-07, 0.9999999269303584, 1.4613927787049656e-07,
    0.9999999355162673, 1.2896746117396564e-07, 0.9999999430933054, 1.1381338588259213e-07,
    0.9999999497800182, 1.0043996118566606e-07, 0.9999999556810214, 8.863795516512015e-08,
    0.9999999608886386, 7.822272129200477e-08, 0.9999999654843447, 6.90313095691799e-08,
    0.999999969540041, 6.091991712323229e-08, 0.9999999731191804, 5.376163835938316e-08,
    0.9999999762777599, 4.744447947988597e-08, 0.9999999790651967, 4.186960630244664e-08,
    0.9999999815251008, 3.694979796523858e-08, 0.9999999836959587, 3.2608082326237145e-08,
    0.9999999856117341, 2.8776531707257138e-08, 0.9999999873023998, 2.539520014171662e-08,
    0.9999999887944072, 2.241118549901845e-08, 0.9999999901110991, 1.9777801812173852e-08,
    0.9999999912730755, 1.7453848859456386e-08, 0.9999999922985162, 1.5402967572444763e-08,
    0.9999999932034643, 1.3593071185594492e-08, 0.9999999940020784, 1.1995843227479102e-08,
    0.9999999947068527, 1.0586294499601652e-08, 0.9999999953288139, 9.34237211155739e-09,
    0.9999999958776927, 8.244614455767397e-09, 0.9999999963620766, 7.27584672374321e-09,
    0.9999999967895439, 6.420912200128389e-09, 0.9999999971667825, 5.6664351305185415e-09,
    0.9999999974996943, 5.000611453043913e-09, 0.9999999977934879, 4.413024119636825e-09,
    0.99999999805276, 3.894480117620338e-09, 0.9999999982815667, 3.4368666417636176e-09,
    0.9999999984834879, 3.033024166565145e-09, 0.9999999986616828, 2.6766344329349267e-09,
    0.9999999988189392, 2.362121596787807e-09, 0.9999999989577175, 2.0845649929827105e-09,
    0.9999999990801889, 1.8396221497688218e-09, 0.9999999991882695, 1.6234608492724646e-09,
    0.9999999992836505, 1.4326991710869588e-09, 0.9999999993678237, 1.2643525809261832e-09,
    0.9999999994421064, 1.1157872365250794e-09, 0.9999999995076606, 9.846787802413578e-10,
    0.999999999565512, 8.689759736540472e-10, 0.9999999996165657, 7.668686052092811e-10,
    0.9999999996616205, 6.767591688170506e-10, 0.9999999997013811, 5.972378703005191e-10,
    0.9999999997364697, 5.270605706649222e-10, 0.9999999997674354, 4.6512932110066616e-10,
    0.9999999997947624, 4.1047518518383067e-10, 0.9999999998188784, 3.6224307952130464e-10,
    0.9999999998401607, 3.196783956670601e-10, 0.9999999998589424, 2.821151940046919e-10,
    0.9999999998755171, 2.4896578488531933e-10, 0.9999999998901442, 2.1971153401405075e-10,
    0.9999999999030527, 1.9389474823201262e-10, 0.9999999999144442, 1.7111151474412033e-10,
    0.9999999999244973, 1.510053817597626e-10, 0.9999999999333691, 1.332617816777771e-10,
    0.9999999999411985, 1.1760310956446365e-10, 0.9999999999481078, 1.0378437992567306e-10,
    0.9999999999542053, 9.158939382162781e-11, 0.9999999999595863, 8.082735635762215e-11,
    0.9999999999643351, 7.132989163004159e-11, 0.9999999999685258, 6.294840842547035e-11,
    0.9999999999722241, 5.555177545831308e-11, 0.9999999999754878, 4.902426977519624e-11,
    0.9999999999783681, 4.3263766228206895e-11, 0.9999999999809099, 3.818013969063365e-11,
    0.999999999983153, 3.369385501730695e-11, 0.9999999999851327, 2.9734722688966677e-11,
    0.9999999999868796, 2.6240800672270826e-11, 0.9999999999884213, 2.3157425314654475e-11,
    0.9999999999897818, 2.0436356112044476e-11, 0.9999999999909824, 1.803502096901667e-11,
    0.999999999992042, 1.5915850143222304e-11, 0.9999999999929772, 1.4045688453407406e-11,
    0.9999999999938024, 1.2395276554810481e-11, 0.9999999999945306, 1.093879316630767e-11,
    0.9999999999951733, 9.653451087286262e-12, 0.9999999999957404, 8.519140683786853e-12,
    0.9999999999962409, 7.518115266128071e-12, 0.9999999999966827, 6.634713435634915e-12,
    0.9999999999970725, 5.855114056486494e-12, 0.9999999999974164, 5.167120019130635e-12,
    0.99999999999772, 4.559967412167024e-12, 0.9999999999979879, 4.02415711712517e-12,
    0.9999999999982243, 3.5513061913775573e-12, 0.999999999998433, 3.1340167140208448e-12,
    0.9999999999986171, 2.7657600427722563e-12, 0.9999999999987796, 2.4407746710391512e-12,
    0.999999999998923, 2.1539760870992946e-12, 0.9999999999990495, 1.9008772251066545e-12,
    0.9999999999991612, 1.6775182633504106e-12, 0.9999999999992598, 1.4804046714359729e-12,
    0.9999999999993467, 1.3064525371141255e-12, 0.9999999999994236, 1.1529403173770903e-12,
    0.9999999999994913, 1.0174662589502515e-12, 0.999999999999551, 8.979108220079866e-13,
    0.9999999999996038, 7.924035192192778e-13, 0.9999999999996504, 6.992936513081782e-13,
    0.9999999999996915, 6.171244812765648e-13, 0.9999999999997277, 5.446104432357133e-13,
    0.9999999999997596, 4.806170292707559e-13, 0.999999999999788, 4.2414303966086393e-13,
    0.9999999999998128, 3.743049187535369e-13, 0.9999999999998348, 3.3032293142218223e-13,
    0.9999999999998542, 2.9150896383274523e-13, 0.9999999999998713, 2.572557576580469e-13,
    0.9999999999998865, 2.2702740930528314e-13, 0.9999999999998999, 2.0035098551372017e-13,
    0.9999999999999116, 1.7680912414563128e-13, 0.999999999999922, 1.5603350440721643e-13,
    0.9999999999999312, 1.3769908433878958e-13, 0.9999999999999393, 1.2151901541771776e-13,
    0.9999999999999464, 1.0724015471126638e-13, 0.9999999999999527, 9.463910436538598e-14,
    0.9999999999999583, 8.351871646583385e-14, 0.9999999999999631, 7.370500858893978e-14,
    0.9999999999999675, 6.504444178471065e-14, 0.9999999999999712, 5.74015184053514e-14,
    0.9999999999999747, 5.065666219637542e-14, 0.9999999999999777, 4.470434748357561e-14,
    0.9999999999999802, 3.945144818632103e-14, 0.9999999999999826, 3.481578082690504e-14,
    0.9999999999999847, 3.072481874080791e-14, 0.9999999999999865, 2.7114557371236157e-14,
    0.999999999999988, 2.3928512895068254e-14, 0.9999999999999895, 2.1116838513353314e-14,
    0.9999999999999907, 1.8635544580413414e-14, 0.9999999999999918, 1.6445810370192e-14,
    0.9999999999999928, 1.4513376712188072e-14, 0.9999999999999936, 1.2808009994549384e-14,
    0.9999999999999943, 1.1303029148462381e-14, 0.999999999999995, 9.974888213341455e-15,
    0.9999999999999956, 8.802807951901428e-15, 0.9999999999999961, 7.76845075160006e-15,
    0.9999999999999966, 6.855633726168028e-15, 0.999999999999997, 6.050075528597776e-15,
    0.9999999999999973, 5.339172914390398e-15, 0.9999999999999977, 4.7118035593130945e-15,
    0.9999999999999979, 4.158152046680879e-15, 0.9999999999999981, 3.669556301671673e-15,
    0.9999999999999983, 3.238372070085035e-15, 0.9999999999999986, 2.857853321266508e-15,
    0.9999999999999988, 2.5220467040587925e-15, 0.9999999999999989, 2.2256984045055725e-15,
    0.999999999999999, 1.964171948063644e-15, 0.9999999999999991, 1.7333756603097168e-15,
    0.9999999999999992, 1.529698651238853e-15, 0.9999999999999993, 1.3499543216061212e-15,
    0.9999999999999994, 1.1913305074480907e-15, 0.9999999999999994, 1.0513454827774744e-15,
    0.9999999999999996, 9.278091320974273e-16, 0.9999999999999996, 8.187886852656813e-16,
    0.9999999999999997, 7.22578478618277e-16, 0.9999999999999997, 6.376732692549188e-16,
    0.9999999999999997, 5.627446849784586e-16, 0.9999999999999998, 4.966204414394336e-16,
    0.9999999999999998, 4.382660013304946e-16, 0.9999999999999998, 3.8676838868229766e-16,
    0.9999999999999998, 3.413219050297626e-16, 0.9999999999999999, 3.012155239730389e-16,
    0.9999999999999999, 2.6582176691660277e-16, 0.9999999999999999, 2.3458688594346625e-16,
    0.9999999999999999, 2.0702220023207473e-16, 0.9999999999999999, 1.8269645047105386e-16,
    0.9999999999999999, 1.6122905165390497e-16, 0.9999999999999999, 1.4228413869122287e-16,
    0.9999999999999999, 1.2556531168192118e-16, 1.0, 1.1081099863136475e-16,
])
_TANH_C3 = -1.0 / 3.0
_TANH_C5 = 2.0 / 15.0
_TANH_C7 = -17.0 / 315.0
_TANH_C9 = 62.0 / 2835.0
_TANH_C11 = -1382.0 / 155925.0
_TANH_C13 = 21844.0 / 6081075.0


@njit(inline="always")
def _tanh(x):
    """``tanh(x)`` within 2.25 ulp (1.52 measured), inlined (the method above); NaN for NaN.

    ``tanh(r)``, ``0 <= r < 1/16``, is its Taylor series to ``r^13`` (Estrin's scheme; the
    next term is below 2e-4 ulp), or to ``r^5`` for ``r < 2^-10`` (below 5e-4 ulp). One copy
    of it serves both branches, written here rather than in a function of its own: the loops
    inline this at each law's call site, and every level of inlining re-runs Numba's passes
    over the inlined code (a copy per branch or a nested function compiled slower, at the
    same speed and bits)."""
    a = abs(x)
    j = 0
    if a < 0.0625:                  # inside the VSOFC's boundary layer: no table, no division
        r = a
    elif a < 19.1:
        j = int(a * 16.0)
        r = a - j * 0.0625
    elif a != a:
        return x
    else:
        return math.copysign(1.0, x)
    r2 = r * r
    r3 = r * r2                     # off the chain of dependent operations: r + r^3 q
    if r < 0.0009765625:
        y = r + r3 * (_TANH_C3 + r2 * _TANH_C5)
    else:
        r4 = r2 * r2
        y = r + r3 * ((_TANH_C3 + r2 * _TANH_C5)
                      + r4 * ((_TANH_C7 + r2 * _TANH_C9) + r4 * (_TANH_C11 + r2 * _TANH_C13)))
    if j > 0:
        T = _TANH_TABLE[2 * j]
        y = T + y * _TANH_TABLE[2 * j + 1] / (1.0 + T * y)
    return math.copysign(y, x)


@njit(inline="always")
def _sign(z):
    return 1.0 if z > 0.0 else (-1.0 if z < 0.0 else 0.0)


@njit(inline="always")
def _switch(swc, slope, z):
    """The VSOFC's switching function: ``sign(z)``, ``tanh(beta z)`` or ``sat(z / phi)``
    (``slope`` is ``beta`` or ``1 / phi``)."""
    if swc == SW_TANH:
        return _tanh(slope * z)
    if swc == SW_SAT:
        v = slope * z
        return 1.0 if v > 1.0 else (-1.0 if v < -1.0 else v)
    return _sign(z)


@njit(inline="always")
def _control(ctype, swc, comp, P, cp, xc, s, y_th, y_rt, rs, thm, thdm, Tm, c0, c1, user):
    """The law: ``(u_c, e, S, aux)`` from the measured hub angle and rate and the reference.

    ``c0, c1`` the controller's states (PID: the integral, unused; VSOFC: ``w``, ``gamma``;
    super-twisting: ``v``, ``gamma``).
    ``swc`` (the VSOFC's switching function, ``SW_*``) and ``comp`` (the compensator) are
    passed apart from ``P`` so that a caller may pass them as constants (the batch loop does:
    one specialised loop per case).
    PID (pid.py): ``e = r_s - theta``, ``u_c = kp e + I - kd theta'``. VSOFC (vsofc.py,
    Eqs. 23, 30, 39, 41b): ``S = e' + lam e``, ``k = (H w + Pi |S| + delta_bar + eta) /
    (1 - delta_B)``, ``u_c = ff T_m - (k sw(S - gamma) + sigma gamma) / b_hat``.
    Super-twisting (sliding_modes.py): ``z = S - gamma`` (or ``S``), ``u_c = ff T_m -
    (k1 |z|^(1/2) sign(z) + v + sigma gamma) / b_hat``; aux carries ``sign(z)`` to _update.
    """
    p0, p1, p2, p3, _, _, _, _, _, beta, _, sigma, ff, inv_bhat, bhat = P
    if ctype == PID:
        e = rs - y_th
        return p0 * e + c0 - p2 * y_rt, e, math.nan, 0.0
    if ctype == LTI:
        # discrete state space on v = [e, e'] (or e), e = theta_m - theta: u = C x + D v + ff T_m
        # (layout: controllers/lti.py, as_array); aux carries e' to _update
        nc = int(p0)
        ni = int(p1)
        e = thm - y_th
        ed = thdm - y_rt
        o = LTI_HEAD + nc * nc + nc * ni
        u = 0.0
        for j in range(nc):
            u += cp[o + j] * xc[j, s]
        u += cp[o + nc] * e
        if ni == 2:
            u += cp[o + nc + 1] * ed
        return u + p2 * Tm, e, math.nan, ed
    if ctype == PYTHON:
        # the controller's own Python output(); it records its channels itself
        uc = _py_output(int(p0), s, y_th, y_rt, rs, thm, thdm, Tm)
        return uc, 0.0, math.nan, 0.0
    if ctype == NUMBA:
        # the user's @njit output(x, p, th, rt, r_s, th_m, th_m', T_m, b_hat, dt); the signals
        # and the second channel wait in the rows after the state for _update and the record
        n = int(p0)
        o = n
        xc[o, s] = y_th
        xc[o + 1, s] = y_rt
        xc[o + 2, s] = rs
        xc[o + 3, s] = thm
        xc[o + 4, s] = thdm
        xc[o + 5, s] = Tm
        uc, r1, r2 = user[0](xc[:n, s], cp[LTI_HEAD:LTI_HEAD + int(p1)], y_th, y_rt, rs, thm,
                             thdm, Tm, bhat, p2)
        xc[o + 6, s] = r2 if p3 > 1.5 else 0.0     # p3: the number of channels
        return uc, 0.0, (r1 if p3 > 0.5 else math.nan), 0.0
    if ctype == STA:
        e = y_th - thm
        Sval = (y_rt - thdm) + p0 * e
        z = Sval - c1 if comp else Sval
        sg = _sign(z)
        uc = ff * Tm - inv_bhat * (p1 * math.sqrt(abs(z)) * sg + c0
                                   + (sigma * c1 if comp else 0.0))
        return uc, e, Sval, sg
    e, Sval, absS, kg, z = _vsofc_gain(P, comp, y_th, y_rt, thm, thdm, c0, c1)
    return _vsofc_torque(P, comp, Tm, kg, _switch(swc, beta, z), c1), e, Sval, absS


@njit(inline="always")
def _vsofc_gain(P, comp, y_th, y_rt, thm, thdm, c0, c1):
    """The VSOFC up to its switching function (Eqs. 23, 39): ``e``, ``S``, ``|S|``, the gain
    ``k = (H w + Pi |S| + delta_bar + eta) / (1 - delta_B)`` and the switching argument
    ``z = S - gamma`` (or ``S``). Apart from :func:`_vsofc_torque` so that the block loop can
    evaluate ``tanh`` between them, in a loop of its own."""
    e = y_th - thm
    Sval = (y_rt - thdm) + P[0] * e
    absS = abs(Sval)
    kg = (P[4] * c0 + P[5] * absS + P[6]) * P[7]
    z = Sval - c1 if comp else Sval
    return e, Sval, absS, kg, z


@njit(inline="always")
def _vsofc_torque(P, comp, Tm, kg, sw, c1):
    """The VSOFC's command from its switching value ``sw`` (Eq. 41b):
    ``u_c = ff T_m - (k sw + sigma gamma) / b_hat``."""
    return P[12] * Tm - P[13] * (kg * sw + (P[11] * c1 if comp else 0.0))


@njit(inline="always")
def _update(ctype, P, cp, xc, xn, s, dt, ew, cw, es, cs, T, uc, e, absS, c0, c1, user):
    """The controller states one sample on, given the applied torque ``T`` (anti-windup).

    PID: ``I += dt (ki e + (T - u_c) / T_t)`` (back-calculation, forward Euler). VSOFC: ``w`` and
    ``gamma`` of Eqs. 28 and 41c, inputs held over the sample (``hold_coefficients``).
    Super-twisting: ``v <- v + dt k2 sign(z)`` (exact: ``sign(z)`` is held), ``gamma`` as the
    VSOFC's. LTI:
    ``x <- A x + B v`` in ``xc[:, s]``, except, with conditional integration on, when the wheel
    is limited (``T != u_c``) and the step would drive the command further past the limit
    (``(u_c - T) C (x_next - x) > 0``): then ``x`` is held.
    """
    p0, p1, p2, p3, Hg, Pig, kconst, inv1m, swc, beta, comp, sigma, ff, inv_bhat, bhat = P
    if ctype == PID:
        return c0 + dt * (p1 * e + p3 * (T - uc)), c1
    if ctype == LTI:
        nc = int(p0)
        ni = int(p1)
        ob = LTI_HEAD + nc * nc
        oc = ob + nc * ni
        du = 0.0
        for i in range(nc):
            acc = cp[ob + i * ni] * e
            if ni == 2:
                acc += cp[ob + i * ni + 1] * absS
            for j in range(nc):
                acc += cp[LTI_HEAD + i * nc + j] * xc[j, s]
            xn[i] = acc
            du += cp[oc + i] * (acc - xc[i, s])
        if not (p3 > 0.5 and T != uc and (uc - T) * du > 0.0):
            for i in range(nc):
                xc[i, s] = xn[i]
        return c0, c1
    if ctype == PYTHON:
        _py_update(int(p0), s, uc, T)
        return c0, c1
    if ctype == NUMBA:
        n = int(p0)
        o = n
        user[1](xc[:n, s], cp[LTI_HEAD:LTI_HEAD + int(p1)], xc[o, s], xc[o + 1, s],
                xc[o + 2, s], xc[o + 3, s], xc[o + 4, s], xc[o + 5, s], bhat, dt, uc, T)
        return c0, c1
    if ctype == STA:
        v = c0 + dt * (p2 * absS)          # absS carries sign(z) here
        if comp:
            return v, es * c1 + cs * bhat * (T - uc)
        return v, c1
    w = ew * c0 + cw * (p2 * absS + p3)
    if comp:
        return w, es * c1 + cs * bhat * (T - uc)
    return w, c1


@njit(inline="always")
def _record(ctype, P, out_ch, k, s, Sval, c0, c1, xc):
    """The controller's recorded channels at sample ``k`` of run ``s``, by the names its class
    declares (``channels``, in this order; ``out_ch`` three ``(steps + 1, B)`` slabs):
    PID ``(integral,)``; VSOFC ``(S, gamma, w)``; super-twisting ``(S, gamma, v)``; a Numba law
    its first ``P[3]`` (at most 2) channels; LTI none; a Python controller writes its own
    channels from the callback (engine._PythonRun)."""
    ch0, ch1, ch2 = out_ch
    if ctype == PID:
        ch0[k, s] = c0
    elif ctype == VSOFC or ctype == STA:
        ch0[k, s] = Sval
        ch1[k, s] = c1
        ch2[k, s] = c0
    elif ctype == NUMBA:
        if P[3] > 0.5:
            ch0[k, s] = Sval
        if P[3] > 1.5:
            ch1[k, s] = xc[xc.shape[0] - 1, s]


@njit(inline="always")
def _actuate(uc, lo, hi, Tprev, rate_step, lag_keep):
    """The applied torque: saturation (Eq. 42), then the rate limit, then the first-order lag."""
    T = uc
    if T > hi:
        T = hi
    elif T < lo:
        T = lo
    if rate_step > 0.0:
        if T > Tprev + rate_step:
            T = Tprev + rate_step
        elif T < Tprev - rate_step:
            T = Tprev - rate_step
    if lag_keep > 0.0:
        T = lag_keep * Tprev + (1.0 - lag_keep) * T
    return T


@njit(inline="always")
def _block_next(p0, p1, p2, p3, g0, g1, c0, c1, d0, d1, x0, x1, u, th, rt):
    """One 2x2 modal block of the exact ZOH update, ``[p0 p1; p2 p3] [x0; x1] + [g0; g1] u``,
    and the block's terms of the next sample's ``theta``, ``theta'``.

    The free response ``v = [p0 p1; p2 p3] [x0; x1]`` is added to the outputs' partial sums
    (``th + c0 v0 + c1 v1``, ``c`` the block's entries of ``C_theta``, ``d`` of ``C_theta'``);
    the caller adds the input's part, ``theta_{k+1} = sum_i c_i v_i + (C_theta Gamma) u_k``
    (:func:`_outputs` of ``Gamma``). That is ``C_theta xi_{k+1}``, reassociated: the sum over
    the state no longer waits for ``u_k``, so only one product and one sum of it lie on the
    step's chain of dependent operations (issue 13; it differs from the sum over
    ``xi_{k+1}`` by rounding only, docs/develop.md). With the appendage inputs,
    ``+ sum_a (C_theta G_a)_a u_a`` after that (:func:`_advance_io`, :func:`_io_gains`)."""
    v0 = p0 * x0 + p1 * x1
    v1 = p2 * x0 + p3 * x1
    return v0 + g0 * u, v1 + g1 * u, th + c0 * v0 + c1 * v1, rt + d0 * v0 + d1 * v1


@njit(inline="always")
def _outputs(Cth, Crt, xi, s):
    """``C_theta xi`` and ``C_theta' xi`` of run ``s``, summed in index order: the first sample's
    ``theta``, ``theta'`` and (of ``Gamma``) the outputs' response to the input held over one
    sample."""
    th = 0.0
    rt = 0.0
    for i in range(xi.shape[0]):
        th += Cth[i, s] * xi[i, s]
        rt += Crt[i, s] * xi[i, s]
    return th, rt


@njit(inline="always")
def _advance_io(Phi, Gam, Cth, Crt, Ga, ua, xi, b, s, u, th, rt):
    """The plant one sample on, modal block ``b`` of sample ``s``, with the appendage inputs:
    :func:`_block_next`, then ``+ G_a u_a`` (their exact ZOH columns); the outputs' partial
    sums returned."""
    i = 2 * b
    v0, v1, th, rt = _block_next(Phi[b, 0, s], Phi[b, 1, s], Phi[b, 2, s], Phi[b, 3, s],
                                 Gam[i, s], Gam[i + 1, s], Cth[i, s], Cth[i + 1, s], Crt[i, s],
                                 Crt[i + 1, s], xi[i, s], xi[i + 1, s], u, th, rt)
    for a in range(Ga.shape[1]):
        v0 += Ga[i, a, s] * ua[a, s]
        v1 += Ga[i + 1, a, s] * ua[a, s]
    xi[i, s] = v0
    xi[i + 1, s] = v1
    return th, rt


@njit(inline="always")
def _io_gains(Cth, Crt, Ga, s, gt, gr):
    """``C_theta G_a`` and ``C_theta' G_a`` of run ``s`` into ``gt[:, s]``, ``gr[:, s]``, each
    column of ``G_a`` summed in index order: the outputs' response to the appendage inputs held
    over one sample (:func:`_block_next`)."""
    for a in range(Ga.shape[1]):
        t = 0.0
        r = 0.0
        for i in range(Ga.shape[0]):
            t += Cth[i, s] * Ga[i, a, s]
            r += Crt[i, s] * Ga[i, a, s]
        gt[a, s] = t
        gr[a, s] = r


@njit(inline="always")
def _io_step(io, xi, k, s):
    """The appendage loop at sample ``k`` of run ``s`` (flexslew.active): the sensors
    ``y = C_y xi (+ noise)``, the law's command ``u_a = sat(C_f x_f + D_f y)`` (held over the
    sample, into ``ua[:, s]``), recorded, and the law's state ``x_f <- A_d x_f + B_d y`` (its
    exact ZOH with ``y`` held)."""
    Ga, Cy, ny, noisy, Af, Bf, Cf, Df, lo, hi, xf, xfn, ys, ua, out_ua, out_y = io
    p = Cy.shape[0]
    n = Cy.shape[1]
    nf = Af.shape[0]
    m = Cf.shape[0]
    for j in range(p):
        acc = 0.0
        for i in range(n):
            acc += Cy[j, i, s] * xi[i, s]
        if noisy:
            acc += ny[k, j, s]
        ys[j] = acc
        out_y[k, j, s] = acc
    for a in range(m):
        v = 0.0
        for f in range(nf):
            v += Cf[a, f] * xf[f, s]
        for j in range(p):
            v += Df[a, j] * ys[j]
        if v > hi[a]:
            v = hi[a]
        elif v < lo[a]:
            v = lo[a]
        ua[a, s] = v
        out_ua[k, a, s] = v
    for f in range(nf):
        acc = 0.0
        for g in range(nf):
            acc += Af[f, g] * xf[g, s]
        for j in range(p):
            acc += Bf[f, j] * ys[j]
        xfn[f] = acc
    for f in range(nf):
        xf[f, s] = xfn[f]


@njit(inline="always")
def _plant_input(db0, dbamp, sinDB_k, T, d):
    """The torque on the true plant: ``(1 + D_B(t_k)) T + d``."""
    return (1.0 + db0 + dbamp * sinDB_k) * T + d


# The loops take their arguments grouped in tuples (see closed_loop).

def _loop_single(ctype, sizes, plant, xi, ref, cp, hold, act, inp, state, outs, status, user,
                 IO, io):
    """The time loop of one recorded run (B == 1): scalar code, stops at divergence.

    The energy is not computed here: :func:`energy_series` fills it in afterwards from
    ``out_xi``. The law, actuator and plant step are the batch loop's own functions. The plant's
    coefficients, the state and the run's scalars are first copied into fresh one-dimensional
    local arrays and scalars (issue 13): the compiler cannot tell the argument arrays from the
    output arrays written every step, so it reloads what it reads from them after every store,
    and the (nb, 4, 1) / (2nb, 1) indexing costs address arithmetic; the same operations in the
    same order, so every bit is the same.
    """
    steps, dt, nb, n = sizes
    Phi, Gam, Cth, Crt = plant
    rs, thm, thdm, Tm, sinDB = ref
    ew, cw, es, cs = hold
    umin, umax, lag_keep, rate_step = act
    db0, dbamp, dist, noise_th, noise_rt, has_noise = inp
    c0, c1, xc, xn = state
    out_th, out_rt, out_Tc, out_T, out_ch, out_E, out_xi = outs
    P = _params(cp)
    swc, comp = P[8], P[10]
    lo, hi, d0, da = umin[0], umax[0], db0[0], dbamp[0]
    ph = np.empty(4 * nb)              # Phi's blocks, row-major, one after the other
    g = np.empty(n)
    ct = np.empty(n)
    cr = np.empty(n)
    x2 = np.empty((n, 1))              # the state; x is the same memory, one-dimensional
    x = x2.reshape(n)
    for b in range(nb):
        for j in range(4):
            ph[4 * b + j] = Phi[b, j, 0]
    for i in range(n):
        g[i] = Gam[i, 0]
        ct[i] = Cth[i, 0]
        cr[i] = Crt[i, 0]
        x[i] = xi[i, 0]
    Tprev = 0.0
    th, rt = _outputs(Cth, Crt, xi, 0)     # theta, theta' at k = 0; later: the plant step's
    ht, hr = _outputs(Cth, Crt, Gam, 0)
    gt = np.zeros((io[0].shape[1] if IO else 0, 1))
    gr = np.zeros(gt.shape)
    if IO:
        _io_gains(Cth, Crt, io[0], 0, gt, gr)
    for k in range(steps + 1):
        for i in range(n):
            out_xi[k, i, 0] = x[i]
        if not (math.isfinite(th) and math.isfinite(rt)):
            status[0] = k
            return
        thm_ = th
        rtm_ = rt
        if has_noise:
            thm_ += noise_th[k, 0]
            rtm_ += noise_rt[k, 0]
        uc, e, Sval, absS = _control(ctype, swc, comp, P, cp, xc, 0, thm_, rtm_, rs[k], thm[k],
                                     thdm[k], Tm[k], c0, c1, user)
        T = _actuate(uc, lo, hi, Tprev, rate_step, lag_keep)
        Tprev = T
        out_th[k, 0] = th
        out_rt[k, 0] = rt
        out_Tc[k, 0] = uc
        out_T[k, 0] = T
        _record(ctype, P, out_ch, k, 0, Sval, c0, c1, xc)
        if IO:
            _io_step(io, x2, k, 0)
        if k == steps:
            return
        c0, c1 = _update(ctype, P, cp, xc, xn, 0, dt, ew, cw, es, cs, T, uc, e, absS, c0, c1,
                         user)
        u = _plant_input(d0, da, sinDB[k], T, dist[k, 0])
        th = 0.0
        rt = 0.0
        if IO:
            for b in range(nb):
                th, rt = _advance_io(Phi, Gam, Cth, Crt, io[0], io[13], x2, b, 0, u, th, rt)
        else:
            for b in range(nb):
                o = 4 * b
                i = 2 * b
                x[i], x[i + 1], th, rt = _block_next(ph[o], ph[o + 1], ph[o + 2], ph[o + 3],
                                                     g[i], g[i + 1], ct[i], ct[i + 1], cr[i],
                                                     cr[i + 1], x[i], x[i + 1], u, th, rt)
        th += ht * u
        rt += hr * u
        for a in range(gt.shape[0]):       # the appendage inputs' share (none without IO)
            th += gt[a, 0] * io[13][a, 0]
            rt += gr[a, 0] * io[13][a, 0]


def _loop_batch(ctype, sizes, r0, plant, R, xi, ref, cp, hold, act, inp, state, outs, record_xi,
                status, user, IO, io):
    """The time loop of a batch: outputs and energy in phases over the batch axis, then the
    single run's law, actuator, controller update and plant step, each a phase."""
    steps, dt, nb, n = sizes
    Phi, Gam, Cth, Crt = plant
    rs, thm, thdm, Tm, sinDB = ref
    ew, cw, es, cs = hold
    umin, umax, lag_keep, rate_step = act
    db0, dbamp, dist, noise_th, noise_rt, has_noise = inp
    c0_init, c1_init, xc, xn = state
    out_th, out_rt, out_Tc, out_T, out_ch, out_E, out_xi = outs
    B = Phi.shape[2]
    P = _params(cp)
    swc, comp = P[8], P[10]
    th_ = np.zeros(B)
    rt_ = np.zeros(B)
    E_ = np.zeros(B)
    y_ = np.zeros(B)
    mth = np.zeros(B)
    mrt = np.zeros(B)
    u_ = np.zeros(B)
    e_ = np.zeros(B)
    S_ = np.zeros(B)
    absS_ = np.zeros(B)
    uc_ = np.zeros(B)
    T_ = np.zeros(B)
    c0 = np.full(B, c0_init)
    c1 = np.full(B, c1_init)
    Tprev = np.zeros(B)
    # metrics only (engine._run(record="metrics")): theta', T_c and the channels given as
    # (1, B) stand-ins are not recorded; theta, T and E always are
    rec_all = out_rt.shape[0] == steps + 1
    ht_ = np.zeros(B)
    hr_ = np.zeros(B)
    gt = np.zeros((io[0].shape[1] if IO else 0, B))
    gr = np.zeros(gt.shape)
    for s in range(B):                  # theta, theta' at k = 0; later: the plant step's
        th_[s], rt_[s] = _outputs(Cth, Crt, xi, s)
        ht_[s], hr_[s] = _outputs(Cth, Crt, Gam, s)
        if IO:
            _io_gains(Cth, Crt, io[0], s, gt, gr)
    for k in range(steps + 1):
        # --- energy E (the outputs theta, theta' are the plant step's) ------------------------
        for s in range(B):
            E_[s] = 0.0
        for r in range(r0, n):
            for s in range(B):
                y_[s] = 0.0
            for j in range(r, n):
                for s in range(B):
                    y_[s] += R[r, j, s] * xi[j, s]
            for s in range(B):
                E_[s] += y_[s] * y_[s]
        if record_xi:
            for i in range(n):
                for s in range(B):
                    out_xi[k, i, s] = xi[i, s]
        for s in range(B):
            if status[s] < 0 and not (math.isfinite(th_[s]) and math.isfinite(rt_[s])
                                      and math.isfinite(E_[s])):
                status[s] = k
            mth[s] = th_[s]
            mrt[s] = rt_[s]
        if has_noise:
            for s in range(B):
                mth[s] += noise_th[k, s]
                mrt[s] += noise_rt[k, s]
        # --- control law, actuator, record, controller states: each a phase over the batch ---
        # the dispatch outside the loop over the batch: each loop a specialised copy of the law
        if ctype == PID:
            for s in range(B):
                uc_[s], e_[s], S_[s], absS_[s] = _control(PID, SW_SIGN, False, P, cp, xc, s,
                                                          mth[s], mrt[s], rs[k], thm[k], thdm[k],
                                                          Tm[k], c0[s], c1[s], user)
        elif ctype == VSOFC and swc == SW_TANH and comp:
            for s in range(B):
                uc_[s], e_[s], S_[s], absS_[s] = _control(VSOFC, SW_TANH, True, P, cp, xc, s,
                                                          mth[s], mrt[s], rs[k], thm[k], thdm[k],
                                                          Tm[k], c0[s], c1[s], user)
        elif ctype == VSOFC and swc == SW_TANH:
            for s in range(B):
                uc_[s], e_[s], S_[s], absS_[s] = _control(VSOFC, SW_TANH, False, P, cp, xc, s,
                                                          mth[s], mrt[s], rs[k], thm[k], thdm[k],
                                                          Tm[k], c0[s], c1[s], user)
        elif ctype == VSOFC and swc == SW_SAT and comp:
            for s in range(B):
                uc_[s], e_[s], S_[s], absS_[s] = _control(VSOFC, SW_SAT, True, P, cp, xc, s,
                                                          mth[s], mrt[s], rs[k], thm[k], thdm[k],
                                                          Tm[k], c0[s], c1[s], user)
        elif ctype == VSOFC and swc == SW_SAT:
            for s in range(B):
                uc_[s], e_[s], S_[s], absS_[s] = _control(VSOFC, SW_SAT, False, P, cp, xc, s,
                                                          mth[s], mrt[s], rs[k], thm[k], thdm[k],
                                                          Tm[k], c0[s], c1[s], user)
        elif ctype == VSOFC and comp:
            for s in range(B):
                uc_[s], e_[s], S_[s], absS_[s] = _control(VSOFC, SW_SIGN, True, P, cp, xc, s,
                                                          mth[s], mrt[s], rs[k], thm[k], thdm[k],
                                                          Tm[k], c0[s], c1[s], user)
        elif ctype == VSOFC:
            for s in range(B):
                uc_[s], e_[s], S_[s], absS_[s] = _control(VSOFC, SW_SIGN, False, P, cp, xc, s,
                                                          mth[s], mrt[s], rs[k], thm[k], thdm[k],
                                                          Tm[k], c0[s], c1[s], user)
        elif ctype == STA and comp:
            for s in range(B):
                uc_[s], e_[s], S_[s], absS_[s] = _control(STA, SW_SIGN, True, P, cp, xc, s,
                                                          mth[s], mrt[s], rs[k], thm[k], thdm[k],
                                                          Tm[k], c0[s], c1[s], user)
        elif ctype == STA:
            for s in range(B):
                uc_[s], e_[s], S_[s], absS_[s] = _control(STA, SW_SIGN, False, P, cp, xc, s,
                                                          mth[s], mrt[s], rs[k], thm[k], thdm[k],
                                                          Tm[k], c0[s], c1[s], user)
        elif ctype == LTI:
            for s in range(B):
                uc_[s], e_[s], S_[s], absS_[s] = _control(LTI, SW_SIGN, False, P, cp, xc, s,
                                                          mth[s], mrt[s], rs[k], thm[k], thdm[k],
                                                          Tm[k], c0[s], c1[s], user)
        elif ctype == NUMBA:
            for s in range(B):
                uc_[s], e_[s], S_[s], absS_[s] = _control(NUMBA, SW_SIGN, False, P, cp, xc, s,
                                                          mth[s], mrt[s], rs[k], thm[k], thdm[k],
                                                          Tm[k], c0[s], c1[s], user)
        else:
            for s in range(B):
                uc_[s], e_[s], S_[s], absS_[s] = _control(PYTHON, SW_SIGN, False, P, cp, xc, s,
                                                          mth[s], mrt[s], rs[k], thm[k], thdm[k],
                                                          Tm[k], c0[s], c1[s], user)
        for s in range(B):
            T_[s] = _actuate(uc_[s], umin[s], umax[s], Tprev[s], rate_step, lag_keep)
        for s in range(B):
            Tprev[s] = T_[s]
            out_th[k, s] = th_[s]
            out_T[k, s] = T_[s]
            out_E[k, s] = E_[s]
        if rec_all:
            for s in range(B):
                out_rt[k, s] = rt_[s]
                out_Tc[k, s] = uc_[s]
                _record(ctype, P, out_ch, k, s, S_[s], c0[s], c1[s], xc)
        if IO:
            for s in range(B):
                _io_step(io, xi, k, s)
        if k == steps:
            break
        for s in range(B):
            c0[s], c1[s] = _update(ctype, P, cp, xc, xn, s, dt, ew, cw, es, cs, T_[s], uc_[s],
                                   e_[s], absS_[s], c0[s], c1[s], user)
        for s in range(B):
            u_[s] = _plant_input(db0[s], dbamp[s], sinDB[k], T_[s], dist[k, s])
        # --- plant: exact ZOH in modal blocks ------------------------------------------------
        for s in range(B):
            th_[s] = 0.0
            rt_[s] = 0.0
        if IO:
            for b in range(nb):
                for s in range(B):
                    th_[s], rt_[s] = _advance_io(Phi, Gam, Cth, Crt, io[0], io[13], xi, b, s,
                                                 u_[s], th_[s], rt_[s])
        else:
            for b in range(nb):
                i = 2 * b
                for s in range(B):
                    xi[i, s], xi[i + 1, s], th_[s], rt_[s] = _block_next(
                        Phi[b, 0, s], Phi[b, 1, s], Phi[b, 2, s], Phi[b, 3, s], Gam[i, s],
                        Gam[i + 1, s], Cth[i, s], Cth[i + 1, s], Crt[i, s], Crt[i + 1, s],
                        xi[i, s], xi[i + 1, s], u_[s], th_[s], rt_[s])
        for s in range(B):
            th_[s] += ht_[s] * u_[s]
            rt_[s] += hr_[s] * u_[s]
            for a in range(gt.shape[0]):   # the appendage inputs' share (none without IO)
                th_[s] += gt[a, s] * io[13][a, s]
                rt_[s] += gr[a, s] * io[13][a, s]


def closed_loop(steps, dt, Phi, Gam, Cth, Crt, Q, xi0,
                rs, thm, thdm, Tm, sinDB,
                ctype, cp, umin, umax, lag_keep, rate_step,
                db0, dbamp, dist, noise_th, noise_rt, has_noise,
                out_th, out_rt, out_Tc, out_T, out_ch, out_E, out_xi, record_xi,
                status, user=None, io=None, metrics=None, energy=True):
    """Run ``steps`` controller samples for a batch of B plants.

    Phi (nb, 4, B) 2x2 blocks row-major, Gam (2nb, B): the exact ZOH update of each plant in
    its real modal (block-diagonal) coordinates xi. Cth, Crt (2nb, B): theta and theta' rows.
    Q (2nb, 2nb, B): energy quadratic form E = xi^T Q xi. Reference arrays (steps+1,) shared.
    cp: controller parameters (see controllers/*.as_array). umin, umax (B): torque limits.
    lag_keep: exp(-dt/tau) (0 = no lag). rate_step: max |dT| per sample (0 = none).
    db0, dbamp (B): D_B(t_k) = db0 + dbamp sinDB[k]. dist (steps+1, B) torque; noise_th,
    noise_rt likewise (or (1, B), unused).
    io: the appendage loop's arrays (flexslew.active, engine._io_arrays; see _io_step), or None.
    Outputs (steps+1, B); out_ch a tuple of three (steps+1, B) arrays: the controller's recorded
    channels (``_record``; a Python controller's are written by its callback); out_xi (steps+1, 2nb, B) when record_xi. status (B,): -1 ok, else
    the sample index at which the state became non-finite (or, in a single run, its energy).
    ``energy=False`` (a single run): the energy pass is left to the caller (:func:`energy_of`)
    when :func:`energy_bounded` shows that no ``E`` can be non-finite; returns whether
    ``out_E`` was filled (always, but for that case). Metrics only (batch loop, B > 1):
    out_rt, out_Tc and the three out_ch given as (1, B) arrays are not written (theta, T, E
    are); a single run records everything. ``metrics = (target, residual_after, out)``, for a
    batch that :func:`block_loop` takes: today's ten metrics of every sample accumulated in the
    loop into ``out`` (B, 10) (order: METRIC_KEYS; as :func:`metrics_batch` computes them from
    the series), and nothing recorded (every output may then be a (1, B) stand-in).

    A batch (B > 1) runs each step in phases, each a loop over the batch (the last axis,
    contiguous): outputs, energy, control law, plant update. A metrics-only batch of a built-in
    PID, VSOFC or super-twisting law without an appendage loop runs in blocks of ``BLOCK``
    samples instead, the whole step vectorised over a block (:func:`_loop_block`). A single run
    (B == 1) runs the same arithmetic fused per step (no loops of length one). Every sample's
    arithmetic is the same, in the same order, in all three forms, so a batch member equals its
    single run bit for bit.

    The one dispatch on the controller code: each loop form has one compiled copy per law
    (:func:`_call`, :func:`_entry`: the code a literal argument, bound as a constant before
    Numba prunes the other laws' branches, :class:`_BindLiterals`); a law is compiled the first
    time it runs. The compiled loops take their arguments grouped in tuples.
    """
    if ctype not in _LAWS:
        raise ValueError(f"controller code {ctype!r}: not a kernel law {sorted(_LAWS)}")
    B = Phi.shape[2]
    single = B == 1 and bool(record_xi)
    plain = io is None
    xi, R, r0, hold, state = _prepare(ctype, dt, Q, xi0, cp)
    sizes = (int(steps), float(dt), Phi.shape[0], 2 * Phi.shape[0])
    ref = (rs, thm, thdm, Tm, sinDB)
    act = (umin, umax, float(lag_keep), float(rate_step))
    inp = (db0, dbamp, dist, noise_th, noise_rt, bool(has_noise))
    outs = (out_th, out_rt, out_Tc, out_T, out_ch, out_E, out_xi)
    if io is None:
        io = no_io(2 * Phi.shape[0], int(steps), B)
    elif ctype not in _LAWS_IO:
        raise ValueError(f"controller code {ctype!r}: no appendage-loop form {sorted(_LAWS_IO)}")
    single_loop, batch_loop, law = _single, _batch, 0   # a built-in law: user slot 0
    if ctype == NUMBA:
        if user is None:
            raise ValueError("a Numba law needs user = (output, update), its @njit functions")
        single_loop, batch_loop, law = _single_numba, _batch_numba, tuple(user)
    # (a user's law: Numba types the pair with its first-class function type and warns, once per
    # compile, that the feature is experimental; docs/controllers.md)
    if single:
        args = (sizes, (Phi, Gam, Cth, Crt), xi, ref, cp, hold, act, inp, state, outs, status)
        _call(single_loop, ctype, args, law, plain, io)
        if not energy and energy_bounded(out_xi, R, r0, status):
            return False
        energy_series(out_xi, R, r0, out_E, status)
    elif block_loop(ctype, B, record_xi, plain) and out_rt.shape[0] != steps + 1:
        # a metrics-only batch of a built-in law: the block loop (same bits, vectorised)
        swc = int(cp[8]) if ctype == VSOFC else 0
        comp = bool(cp[10] > 0.5) if ctype in (VSOFC, STA) else False
        fused = metrics is not None
        mp = (float(metrics[0]), float(metrics[1]), metrics[2]) if fused else (0.0, 0.0,
                                                                               np.empty((1, 1)))
        args = (comp, fused, int(steps), float(dt), (Phi, Gam, Cth, Crt), R, xi, ref, cp, hold,
                act, inp, state, (out_th, out_T, out_E), status, mp)
        consts = (2 * Phi.shape[0], int(r0), swc)
        _block_entry(ctype, consts, args)(ctype, *consts, *args)
    elif metrics is not None:
        raise ValueError("metrics in the loop: only the block loop's runs (block_loop)")
    else:
        args = (sizes, r0, (Phi, Gam, Cth, Crt), R, xi, ref, cp, hold, act, inp, state, outs,
                bool(record_xi), status)
        _call(batch_loop, ctype, args, law, plain, io)
    return True


def _call(loop, ctype, args, law, plain, io):
    """Run the loop form ``loop`` of law ``ctype`` on ``args``; the law, the user-law slot
    ``law`` (0 for a built-in law; a user's pair of functions is typed, not literal) and the
    appendage-loop switch (not ``plain``) compiled in."""
    full = (ctype,) + args + (law, not plain, io)
    n = len(full)
    literal = (0, n - 2) if isinstance(law, tuple) else (0, n - 3, n - 2)
    _entry(loop, full, literal)(*full)


def _prepare(ctype, dt, Q, xi0, cp):
    """The modal state, the energy factor ``R`` (rows ``>= r0``), the filters' hold
    coefficients and the controller's initial state, for the loops. (Plain Python: a compiled
    copy cost more at the first run than all its calls.)"""
    B = Q.shape[2]
    xi = xi0.copy()
    R, r0 = energy_factor(Q)           # E = xi^T Q xi = |R xi|^2 (rows r >= r0)
    dt = float(dt)
    if ctype == VSOFC:
        ew, cw = hold_coefficients(float(cp[1]), dt)
        es, cs = hold_coefficients(float(cp[11]), dt)
        c0 = float(cp[12])             # w(0) = w0
    elif ctype == STA:
        ew = cw = 0.0
        es, cs = hold_coefficients(float(cp[11]), dt)
        c0 = float(cp[12])             # v(0) = v0
    else:
        ew = cw = es = cs = c0 = 0.0   # the PID's integral starts at 0
    c1 = 0.0                           # gamma(0) = 0
    # the LTI controller's state (nc, B), x(0) = 0, and a scratch row (unused by the others)
    nc = int(cp[0]) if ctype == LTI else (int(cp[0]) + 7 if ctype == NUMBA else 1)
    xc = np.zeros((nc, B))
    if ctype == NUMBA:     # x(0) after the parameters; 7 rows for the signals and channel 2
        o = LTI_HEAD + int(cp[1])
        xc[:int(cp[0]), :] = cp[o:o + int(cp[0]), None]
    xn = np.zeros(nc)
    return xi, R, r0, (ew, cw, es, cs), (c0, c1, xc, xn)


# --- the compiled loops: one dispatcher per loop form, one compiled copy per law ------------
# Each loop form is one Python function compiled by one dispatcher. The law (``ctype``), the
# user-law slot (``user``: 0 for a built-in law) and the appendage-loop switch (``IO``) are
# *literal* arguments: Numba compiles one copy per combination used, with the other laws'
# branches pruned before typing, so a law is compiled the first time it runs and only then.
# (The loops used to be inlined into one wrapper per law; the inliner deep-copies the whole
# loop's IR, which was half of a law's compile time: issue 13, "cold start".)
# A user's Numba law is compiled by a second dispatcher of the same functions that is NOT
# cached on disk: the disk cache keys on this file and the argument types, and a user's
# function edited in another file would be served stale (the in-process table keys on the
# dispatcher object itself, which is exact).
@register_pass(mutates_CFG=False, analysis_only=False)
class _BindLiterals(FunctionPass):
    """Each argument typed as a literal becomes that constant in the function's IR, before
    Numba's dead-branch pruning: the branches of the other laws (``if ctype == PID``, in the
    inlined formulas too) are then removed before typing, as for a constant written in the
    code. (Numba's pruning compares a literal argument by its type only, not its value.)"""
    _name = "flexslew_bind_literals"

    def __init__(self):
        FunctionPass.__init__(self)

    def run_pass(self, state):
        changed = False
        for block in state.func_ir.blocks.values():
            for stmt in block.body:
                if isinstance(stmt, ir.Assign) and isinstance(stmt.value, ir.Arg):
                    ty = state.args[stmt.value.index]
                    if isinstance(ty, types.Literal):
                        stmt.value = ir.Const(ty.literal_value, stmt.value.loc)
                        changed = True
        if changed:                    # the pruning reads the definitions table
            state.func_ir._definitions = build_definitions(state.func_ir.blocks)
        return changed


class _LiteralCompiler(CompilerBase):
    """Numba's nopython pipeline with :class:`_BindLiterals` after the IR is built."""

    def define_pipelines(self):
        pm = DefaultPassBuilder.define_nopython_pipeline(self.state)
        pm.add_pass_after(_BindLiterals, IRProcessing)
        pm.finalize()
        return [pm]


_single = njit(cache=True, nogil=True, pipeline_class=_LiteralCompiler)(_loop_single)
_batch = njit(cache=True, nogil=True, pipeline_class=_LiteralCompiler)(_loop_batch)
_single_numba = njit(nogil=True, pipeline_class=_LiteralCompiler)(_loop_single)
_batch_numba = njit(nogil=True, pipeline_class=_LiteralCompiler)(_loop_batch)

#: the laws of the compiled loops; those with an appendage-loop form (flexslew.active)
_LAWS = frozenset({PID, VSOFC, LTI, PYTHON, STA, NUMBA})
_LAWS_IO = frozenset({PID, VSOFC, STA, LTI})
_ENTRIES: dict = {}


def _entry(disp, args, literal):
    """The compiled copy of ``disp`` for ``args``, the arguments at the positions ``literal``
    typed as literals (their values compiled in) and the others by their types: compiled (or
    read from the disk cache) on first use, then taken from a table. (Calling a dispatcher
    with ``literally`` arguments would re-run Numba's front end on every call to find them
    literal: ~25 ms or more, measured.) The table is keyed on each argument's type
    fingerprint, what Numba's own dispatcher keys its type cache on (0.2 us for the whole
    call, where ``typeof`` of every argument took 0.4 ms: 8 ns per step of a 60 s run)."""
    key = (disp,) + tuple((type(a), a) if i in literal else _arg_key(a)
                          for i, a in enumerate(args))
    entry = _ENTRIES.get(key)
    if entry is None:
        sig = tuple(types.literal(a) if i in literal else typeof(a)
                    for i, a in enumerate(args))
        entry = _ENTRIES[key] = disp.compile(sig)
    return entry


def _arg_key(a):
    """A hashable stand-in for ``typeof(a)``: the type fingerprint (equal fingerprints, equal
    Numba types), or the type itself where there is none (a user's functions)."""
    if _fingerprint is None:
        return typeof(a)
    try:
        return _fingerprint(a)
    except NotImplementedError:     # what Numba raises for such a value: a dispatcher, a str
        return typeof(a)


def no_io(n: int, steps: int, B: int):
    """The appendage-loop arguments of a run without one (never read: the loops compiled
    with ``IO = False`` skip it); the arrays' types are the real ones'."""
    z1, z2, z3 = np.zeros(0), np.zeros((0, 0)), np.zeros((0, 0, 0))
    return (z3, z3, z3, False, z2, z2, z2, z2, z1, z1, z2, z1, z1, z2, z3, z3)


# --- the block loop: a batch in blocks of BLOCK samples, each step vectorised over a block ----
# The phase loop above runs each operation as a loop over the whole batch; LLVM vectorises
# those loops only behind run-time alias checks, and their set-up costs more than their work at
# a campaign's batch sizes. Here every number a sample needs lives in one flat array, a block
# of BLOCK samples at a time (rows: state, coefficients, its own scalars; lanes: the samples),
# indexed with unsigned integers (no wrap-around of negative indices) at offsets that are
# compile-time constants (the state size n, the energy's first row r0 and the law are literal
# arguments: one compiled copy per combination used). LLVM then proves that no two rows
# overlap and runs the whole step of a block as vector code. ``tanh`` (``_tanh``, as in the
# single run) runs in a loop of its own between the law's two halves: its branches and table
# lookup in the law's loop stopped the vectoriser (the batch ran 1.7x slower).
# Each sample's operations are those of the single run, in the same order: a row of a block
# run equals its single run bit for bit (tests/test_engine_block.py).
BLOCK = 8


#: the lane stride of the packed array, unsigned: element ``(row, lane s)`` of the block at
#: offset ``o`` is ``o + uint64(row) * UB + s`` (written out: an inline function per access
#: doubled the compile time)
UB = np.uint64(BLOCK)


@njit(inline="always")
def _block_rows(n, r0):
    """Row offsets of a block: state xi (n, from row 0), Phi (2n: the nb 2x2 blocks row-major),
    Gam, Cth, Crt (n each), R's rows r0..n-1 from the diagonal on, the energy bound's
    weights ``w_r0 .. w_n-1`` (:func:`_energy_weights`), then one row per sample
    scalar (the law's states, the torque held, limits, D_B, status, this step's inputs and the
    law's intermediate values), then the nine metric accumulators (from row ``A0``), the
    two saturation thresholds, this step's ``theta``, ``theta'`` (from the last plant step,
    :func:`_block_next`) and ``C_theta Gamma``, ``C_theta' Gamma``; the last is the number of
    rows."""
    PHI = n
    GAM = PHI + 2 * n
    CTH = GAM + n
    CRT = CTH + n
    RR = CRT + n
    DG = RR + (n - r0) * (n - r0 + 1) // 2
    C0 = DG + (n - r0)
    return (PHI, GAM, CTH, CRT, RR, DG, C0, C0 + 1, C0 + 2, C0 + 3, C0 + 4, C0 + 5, C0 + 6,
            C0 + 7, C0 + 8, C0 + 9, C0 + 10, C0 + 11, C0 + 12, C0 + 13, C0 + 14, C0 + 15,
            C0 + 16, C0 + 17, C0 + 18, C0 + 27, C0 + 28, C0 + 29, C0 + 30, C0 + 31,
            C0 + 32, C0 + 33)


#: the slack of the energy bound (_energy_needed): the rounding of the exact E, of the weights
#: and of the bound, at most (1 + 2^-53)^(8 n) (1 + 3e-10) < 1 + 1e-9 for states up to
#: n = 10^5; ENERGY_FLOOR covers what underflow leaves (below 1e-600 in both sums: each is a
#: sum of squares of sums, so an underflowed term's error is relative to the term it is in)
ENERGY_SLACK = 1.0 + 1e-9
ENERGY_FLOOR = 1e-290


@njit(inline="always")
def _energy_weights(R, r0, g, c, w):
    """``w[i] = sqrt(D_i)``, ``D_i = sum_j (|R|^T |R|)_ij = sum_r |R_ri| c_r`` with the row
    sums ``c_r = sum_j |R_rj|`` (into ``c``), for ``r0 <= i < n`` of run ``g`` (rows ``r >=
    r0``, upper triangular): the weights of :func:`_energy_needed`'s bound. A term ``|R_ri|
    c_r`` that is not zero but below ``ENERGY_FLOOR`` (it would lose digits to underflow; no
    plant's energy form has such an entry) makes ``w[i]`` inf: that run's energy is then
    always computed."""
    n = R.shape[0]
    for r in range(r0, n):
        s = 0.0
        for j in range(r, n):
            s += abs(R[r, j, g])
        c[r] = s
    for i in range(r0, n):
        d = 0.0
        for r in range(r0, i + 1):
            a = abs(R[r, i, g])
            if a != 0.0 and a * c[r] < ENERGY_FLOOR:
                d = math.inf
                break
            d += a * c[r]
        w[i] = math.sqrt(d)


@njit(inline="always")
def _energy_needed(bnd, peakE, resE, k, i0):
    """Whether sample ``k``'s energy can move the peak-energy metrics (``peakE`` before the
    residual window, ``resE`` in it, NaN until its first sample): 0 when ``bnd = sum_i (w_i
    xi_i)^2`` (:func:`_energy_weights`) bounds it strictly below them, else 1.

    The bound holds for the computed ``E = fl(|R xi|^2)``: ``|fl(y_r)| <= (1 + u)^n sum_j
    |R_rj| |xi_j|``, so ``fl(E) <= (1 + u)^(3n) |xi|^T (|R|^T |R|) |xi|``, and ``2 |xi_i
    xi_j| <= xi_i^2 + xi_j^2`` gives ``|xi|^T A |xi| <= sum_i (sum_j A_ij) xi_i^2`` for the
    symmetric non-negative ``A = |R|^T |R|``; ``ENERGY_SLACK`` and ``ENERGY_FLOOR`` cover the
    rounding and underflow (``w_i xi_i`` is formed before it is squared, as ``y_r`` is: an
    ``xi_i^2`` that underflows would lose the bound when ``D_i`` is large). A skipped ``E``
    is finite (it is below a finite metric) and smaller than both metrics, which are then
    positive: reading it as 0.0 moves neither, nor the divergence check. NaN or inf anywhere:
    needed."""
    thr = peakE if k < i0 else resE
    return 0 if bnd * ENERGY_SLACK + ENERGY_FLOOR < thr else 1


def _loop_block(ctype, n, r0, swc, comp, fused, steps, dt, plant, R, xi, ref, cp, hold, act,
                inp, state, outs, status, mp):
    Phi, Gam, Cth, Crt = plant
    rs, thm, thdm, Tm, sinDB = ref
    ew, cw, es, cs = hold
    umin, umax, lag_keep, rate_step = act
    db0, dbamp, dist, noise_th, noise_rt, has_noise = inp
    c0_init, c1_init, xc, xn = state
    out_th, out_T, out_E = outs
    target, residual_after, mout = mp
    band, sg, i0 = _metrics_consts(dt, target, residual_after)
    a0 = _metrics_start()
    (PHI, GAM, CTH, CRT, RR, DG, C0, C1, TP, UMIN, UMAX, DB0, DBA, ST, DI, NTH, NRT, TH, EN, EE,
     ABSS, UC, KG, Z, A0, HIR, LOR, THN, RTN, HT, HR, ROWS) = _block_rows(n, r0)
    P = _params(cp)
    beta = P[9]
    split = ctype == VSOFC and swc == SW_TANH
    B = Phi.shape[2]
    nblk = (B + BLOCK - 1) // BLOCK
    # pack: lanes past B (the last block's padding) stay zero and are never written out
    W = np.zeros(nblk * ROWS * BLOCK)
    csum = np.empty(n)                  # _energy_weights' row sums and weights, per sample
    wsum = np.empty(n)
    for g in range(B):
        o = np.uint64((g // BLOCK) * ROWS * BLOCK)
        s = np.uint64(g % BLOCK)
        for i in range(n):
            W[(o + np.uint64(i) * UB + s)] = xi[i, g]
            W[(o + np.uint64(GAM + i) * UB + s)] = Gam[i, g]
            W[(o + np.uint64(CTH + i) * UB + s)] = Cth[i, g]
            W[(o + np.uint64(CRT + i) * UB + s)] = Crt[i, g]
        for b in range(n // 2):
            for j in range(4):
                W[(o + np.uint64(PHI + 4 * b + j) * UB + s)] = Phi[b, j, g]
        q = RR
        for r in range(r0, n):
            for j in range(r, n):
                W[(o + np.uint64(q) * UB + s)] = R[r, j, g]
                q += 1
        _energy_weights(R, r0, g, csum, wsum)
        for j in range(r0, n):
            W[(o + np.uint64(DG + j - r0) * UB + s)] = wsum[j]
        W[(o + np.uint64(C0) * UB + s)] = c0_init
        W[(o + np.uint64(C1) * UB + s)] = c1_init
        W[(o + np.uint64(UMIN) * UB + s)] = umin[g]
        W[(o + np.uint64(UMAX) * UB + s)] = umax[g]
        W[(o + np.uint64(DB0) * UB + s)] = db0[g]
        W[(o + np.uint64(DBA) * UB + s)] = dbamp[g]
        W[(o + np.uint64(ST) * UB + s)] = status[g]
        for q in range(9):
            W[(o + np.uint64(A0 + q) * UB + s)] = a0[q]
        W[(o + np.uint64(HIR) * UB + s)] = umax[g] * (1.0 - 1e-9)
        W[(o + np.uint64(LOR) * UB + s)] = umin[g] * (1.0 - 1e-9)
        W[(o + np.uint64(THN) * UB + s)], W[(o + np.uint64(RTN) * UB + s)] = _outputs(
            Cth, Crt, xi, g)
        W[(o + np.uint64(HT) * UB + s)], W[(o + np.uint64(HR) * UB + s)] = _outputs(
            Cth, Crt, Gam, g)
    for g in range(B, nblk * BLOCK):
        # the padding lanes' energy maxima (never written out) at inf: their E is never
        # needed, so a partial block skips as a full one does
        o = np.uint64((g // BLOCK) * ROWS * BLOCK)
        s = np.uint64(g % BLOCK)
        W[(o + np.uint64(A0 + 6) * UB + s)] = math.inf
        W[(o + np.uint64(A0 + 7) * UB + s)] = math.inf
    for k in range(steps + 1):
        rsk = rs[k]
        thmk = thm[k]
        thdmk = thdm[k]
        Tmk = Tm[k]
        sk = sinDB[k]
        kf = float(k)
        more = k < steps
        for bl in range(nblk):
            o = np.uint64(bl * ROWS * BLOCK)
            # this step's inputs of the block's samples, into their rows
            for s_ in range(BLOCK):
                g = bl * BLOCK + s_
                if g < B:
                    s = np.uint64(s_)
                    W[(o + np.uint64(DI) * UB + s)] = dist[k, g]
                    if has_noise:
                        W[(o + np.uint64(NTH) * UB + s)] = noise_th[k, g]
                        W[(o + np.uint64(NRT) * UB + s)] = noise_rt[k, g]
            # the energy E = |R xi|^2: in the metrics-only loop, only where it can move a
            # metric (_energy_needed); the others read 0.0, below any metric it could move
            need = 1
            if fused:
                need = 0
                for s_ in range(BLOCK):
                    s = np.uint64(s_)
                    bnd = 0.0
                    for j in range(r0, n):
                        t = W[(o + np.uint64(DG + j - r0) * UB + s)] * W[(o + np.uint64(j) * UB + s)]
                        bnd += t * t
                    need |= _energy_needed(bnd, W[(o + np.uint64(A0 + 6) * UB + s)],
                                           W[(o + np.uint64(A0 + 7) * UB + s)], k, i0)
            if need:
                for s_ in range(BLOCK):
                    s = np.uint64(s_)
                    E = 0.0
                    q = RR
                    for r in range(r0, n):
                        y = 0.0
                        for j in range(r, n):
                            y += W[(o + np.uint64(q) * UB + s)] * W[(o + np.uint64(j) * UB + s)]
                            q += 1
                        E += y * y
                    W[(o + np.uint64(EN) * UB + s)] = E
            else:
                for s_ in range(BLOCK):
                    W[(o + np.uint64(EN) * UB + np.uint64(s_))] = 0.0
            # outputs, status and the law (up to tanh): vector code over the block
            for s_ in range(BLOCK):
                s = np.uint64(s_)
                th = W[(o + np.uint64(THN) * UB + s)]
                rt = W[(o + np.uint64(RTN) * UB + s)]
                E = W[(o + np.uint64(EN) * UB + s)]
                st = W[(o + np.uint64(ST) * UB + s)]
                bad = not (math.isfinite(th) and math.isfinite(rt) and math.isfinite(E))
                W[(o + np.uint64(ST) * UB + s)] = kf if (st < 0.0 and bad) else st
                mth = th
                mrt = rt
                if has_noise:
                    mth += W[(o + np.uint64(NTH) * UB + s)]
                    mrt += W[(o + np.uint64(NRT) * UB + s)]
                c0 = W[(o + np.uint64(C0) * UB + s)]
                c1 = W[(o + np.uint64(C1) * UB + s)]
                if split:
                    e, _, absS, kg, z = _vsofc_gain(P, comp, mth, mrt, thmk, thdmk, c0, c1)
                    W[(o + np.uint64(KG) * UB + s)] = kg
                    W[(o + np.uint64(Z) * UB + s)] = z
                else:
                    uc, e, _, absS = _control(ctype, swc, comp, P, cp, xc, 0, mth, mrt, rsk,
                                              thmk, thdmk, Tmk, c0, c1, 0)
                    W[(o + np.uint64(UC) * UB + s)] = uc
                W[(o + np.uint64(EE) * UB + s)] = e
                W[(o + np.uint64(ABSS) * UB + s)] = absS
                W[(o + np.uint64(TH) * UB + s)] = th
            if split:
                for s_ in range(BLOCK):
                    s = np.uint64(s_)
                    z = W[(o + np.uint64(Z) * UB + s)]
                    W[(o + np.uint64(Z) * UB + s)] = _tanh(beta * z)
            # the law's torque, the actuator, the controller states and the plant step
            for s_ in range(BLOCK):
                s = np.uint64(s_)
                c0 = W[(o + np.uint64(C0) * UB + s)]
                c1 = W[(o + np.uint64(C1) * UB + s)]
                if split:
                    uc = _vsofc_torque(P, comp, Tmk, W[(o + np.uint64(KG) * UB + s)], W[(o + np.uint64(Z) * UB + s)], c1)
                else:
                    uc = W[(o + np.uint64(UC) * UB + s)]
                Tp = W[(o + np.uint64(TP) * UB + s)]
                T = _actuate(uc, W[(o + np.uint64(UMIN) * UB + s)], W[(o + np.uint64(UMAX) * UB + s)], Tp, rate_step,
                             lag_keep)
                W[(o + np.uint64(TP) * UB + s)] = T
                if fused:
                    a = _metrics_step((W[(o + np.uint64(A0) * UB + s)], W[(o + np.uint64(A0 + 1) * UB + s)],
                                       W[(o + np.uint64(A0 + 2) * UB + s)], W[(o + np.uint64(A0 + 3) * UB + s)],
                                       W[(o + np.uint64(A0 + 4) * UB + s)], W[(o + np.uint64(A0 + 5) * UB + s)],
                                       W[(o + np.uint64(A0 + 6) * UB + s)], W[(o + np.uint64(A0 + 7) * UB + s)],
                                       W[(o + np.uint64(A0 + 8) * UB + s)]), k, steps, W[(o + np.uint64(TH) * UB + s)], T,
                                      Tp, W[(o + np.uint64(EN) * UB + s)], target, band, sg,
                                      W[(o + np.uint64(HIR) * UB + s)], W[(o + np.uint64(LOR) * UB + s)], dt, i0)
                    for q in range(9):
                        W[(o + np.uint64(A0 + q) * UB + s)] = a[q]
                if more:
                    c0, c1 = _update(ctype, P, cp, xc, xn, 0, dt, ew, cw, es, cs, T, uc,
                                     W[(o + np.uint64(EE) * UB + s)], W[(o + np.uint64(ABSS) * UB + s)], c0, c1, 0)
                    W[(o + np.uint64(C0) * UB + s)] = c0
                    W[(o + np.uint64(C1) * UB + s)] = c1
                    u = _plant_input(W[(o + np.uint64(DB0) * UB + s)], W[(o + np.uint64(DBA) * UB + s)], sk, T,
                                     W[(o + np.uint64(DI) * UB + s)])
                    th = 0.0
                    rt = 0.0
                    for b in range(n // 2):
                        (W[(o + np.uint64(2 * b) * UB + s)], W[(o + np.uint64(2 * b + 1) * UB + s)],
                         th, rt) = _block_next(
                            W[(o + np.uint64(PHI + 4 * b) * UB + s)], W[(o + np.uint64(PHI + 4 * b + 1) * UB + s)],
                            W[(o + np.uint64(PHI + 4 * b + 2) * UB + s)], W[(o + np.uint64(PHI + 4 * b + 3) * UB + s)],
                            W[(o + np.uint64(GAM + 2 * b) * UB + s)], W[(o + np.uint64(GAM + 2 * b + 1) * UB + s)],
                            W[(o + np.uint64(CTH + 2 * b) * UB + s)], W[(o + np.uint64(CTH + 2 * b + 1) * UB + s)],
                            W[(o + np.uint64(CRT + 2 * b) * UB + s)], W[(o + np.uint64(CRT + 2 * b + 1) * UB + s)],
                            W[(o + np.uint64(2 * b) * UB + s)], W[(o + np.uint64(2 * b + 1) * UB + s)], u, th,
                            rt)
                    W[(o + np.uint64(THN) * UB + s)] = th + W[(o + np.uint64(HT) * UB + s)] * u
                    W[(o + np.uint64(RTN) * UB + s)] = rt + W[(o + np.uint64(HR) * UB + s)] * u
            if not fused:
                for s_ in range(BLOCK):
                    g = bl * BLOCK + s_
                    if g < B:
                        s = np.uint64(s_)
                        out_th[k, g] = W[(o + np.uint64(TH) * UB + s)]
                        out_T[k, g] = W[(o + np.uint64(TP) * UB + s)]
                        out_E[k, g] = W[(o + np.uint64(EN) * UB + s)]
    for g in range(B):
        o = np.uint64((g // BLOCK) * ROWS * BLOCK)
        s = np.uint64(g % BLOCK)
        status[g] = int(W[(o + np.uint64(ST) * UB + s)])
        if fused:
            _metrics_row((W[(o + np.uint64(A0) * UB + s)], W[(o + np.uint64(A0 + 1) * UB + s)], W[(o + np.uint64(A0 + 2) * UB + s)],
                          W[(o + np.uint64(A0 + 3) * UB + s)], W[(o + np.uint64(A0 + 4) * UB + s)], W[(o + np.uint64(A0 + 5) * UB + s)],
                          W[(o + np.uint64(A0 + 6) * UB + s)], W[(o + np.uint64(A0 + 7) * UB + s)], W[(o + np.uint64(A0 + 8) * UB + s)]),
                         W[(o + np.uint64(TH) * UB + s)], steps + 1, dt, target, mout, g)


#: the block loop's dispatcher, and the laws it runs (the other laws, and recorded or appendage
#: batches, take _loop_batch)
_block_c = njit(cache=True, nogil=True, pipeline_class=_LiteralCompiler)(_loop_block)
_BLOCK_LAWS = frozenset({PID, VSOFC, STA})


def block_loop(ctype, B, record_xi, plain=True) -> bool:
    """Whether a batch runs in the block loop when it records metrics only: a built-in PID,
    VSOFC or super-twisting law, more than one sample, no modal states recorded, no appendage
    loop (``plain``). Such a batch can also have its metrics accumulated in the loop
    (``closed_loop(metrics=...)``: nothing recorded)."""
    return ctype in _BLOCK_LAWS and B > 1 and not record_xi and plain


def _block_entry(ctype, consts, args):
    """The compiled block loop of law ``ctype`` for the constants ``consts`` (n, r0, swc: the
    state size, the energy's first row and the VSOFC's switching function; one copy per
    combination) and the types of ``args`` (the compensator and the in-loop metrics are plain
    arguments: selects, not calls; fewer copies to compile)."""
    full = (ctype,) + tuple(consts) + tuple(args)
    return _entry(_block_c, full, range(len(consts) + 1))


def metrics_kernel(th, T, E, col, dt, target, umin, umax, residual_after, out):
    """The metrics of run ``col`` of (steps+1, B) series into ``out`` (order: METRIC_KEYS):
    :func:`metrics_batch` on the one column (the one copy of the formulas). Plain Python, so
    that a single run and a campaign share one compiled ``metrics_batch`` (one compile at the
    first run, not two)."""
    metrics_batch(th, T, E, col, col + 1, dt, target, np.full(1, umin), np.full(1, umax),
                  residual_after, out.reshape(1, out.shape[0]))


@njit(inline="always")
def _metrics_start():
    """The accumulators of one run's metrics before its first sample (order of
    :func:`_metrics_step`)."""
    return (-1.0, -1e300, 0.0, 0.0, 0.0, 0.0, 0.0, math.nan, 0.0)


@njit(inline="always")
def _metrics_step(acc, k, steps, v, T, Tp, E, target, band, sg, hi, lo, dt, i0):
    """The accumulators after sample ``k`` (theta ``v``, torque ``T``, the previous torque
    ``Tp``, energy ``E``), in time order: the last sample outside the 2 % band, the peak of
    ``sign(target) theta``, the peak ``|T|``, the samples at a limit (``hi``, ``lo``: the
    limits less 1e-9 of them), the total variation ``sum |T_k - T_(k-1)|``, the effort
    ``sum |T_k| dt`` (k < steps), the peak ``E``, the peak ``E`` from sample ``i0`` on (NaN
    before), and ``sum (theta - target)^2`` since the band was last left (the RMS error after
    settling, known once the run ends)."""
    last_out, peak, peakT, sat, tv, effort, peakE, resE, sq = acc
    d = v - target
    if abs(d) > band:
        last_out = float(k)
        sq = 0.0
    else:
        sq += d * d
    if v * sg > peak:
        peak = v * sg
    a = abs(T)
    if a > peakT:
        peakT = a
    if T >= hi or T <= lo:
        sat += 1.0
    if k > 0:
        tv += abs(T - Tp)
    if k < steps:
        effort += a * dt
    if E > peakE:
        peakE = E
    if k >= i0 and (math.isnan(resE) or E > resE):
        resE = E
    return (last_out, peak, peakT, sat, tv, effort, peakE, resE, sq)


@njit(inline="always")
def _metrics_row(acc, th_end, m, dt, target, out, j):
    """Row ``j`` of ``out`` (order: METRIC_KEYS) from a run's accumulators after its last
    sample (``m`` samples; ``th_end``: theta at the last)."""
    last_out, peak, peakT, sat, tv, effort, peakE, resE, sq = acc
    steps = m - 1
    if last_out == steps:
        out[j, 0] = math.nan
        settle = float(m)
    else:
        settle = last_out + 1.0
        out[j, 0] = settle * dt
    overshoot = 0.0
    if target != 0.0:
        overshoot = max(0.0, (peak - abs(target)) / abs(target) * 100.0)
    out[j, 1] = overshoot
    out[j, 2] = abs(th_end - target) * 180.0 / math.pi
    out[j, 3] = peakT
    out[j, 4] = sat / m
    out[j, 5] = tv / (steps * dt)
    out[j, 6] = effort
    out[j, 7] = peakE
    out[j, 8] = resE
    rms = math.nan
    if settle < m:
        rms = math.sqrt(sq / (m - settle)) * 180.0 / math.pi
    out[j, 9] = rms


@njit(inline="always")
def _metrics_consts(dt, target, residual_after):
    """The 2 % band, the sign of the slew and the first sample of the residual window."""
    return (0.02 * abs(target), 1.0 if target >= 0 else -1.0,
            int(math.ceil(residual_after / dt - 1e-9)))


@njit(cache=True, nogil=True)
def metrics_batch(th, T, E, c0, c1, dt, target, umin, umax, residual_after, out):
    """The metrics of runs (columns) ``c0 <= j < c1`` of time-major (steps+1, B) series into
    row ``j - c0`` of ``out`` (order: METRIC_KEYS); ``umin``, ``umax``: one limit per run,
    indexed ``j - c0``. One pass over the time axis, one set of accumulators per run
    (:func:`_metrics_step`; the runs in the inner, contiguous axis); each run's operations are
    the same, in the same order, whatever ``c0``, ``c1`` and ``B``, and the same as the block
    loop's, which accumulates them as it runs: a batch row equals its single run bit for
    bit."""
    m = th.shape[0]
    steps = m - 1
    nr = c1 - c0
    band, sg, i0 = _metrics_consts(dt, target, residual_after)
    acc = np.empty((nr, 9))
    a0 = _metrics_start()
    for j in range(nr):
        for q in range(9):
            acc[j, q] = a0[q]
    hi = np.empty(nr)
    lo = np.empty(nr)
    for j in range(nr):
        hi[j] = umax[j] * (1.0 - 1e-9)
        lo[j] = umin[j] * (1.0 - 1e-9)
    for k in range(m):
        for j in range(nr):
            Tp = T[k - 1, c0 + j] if k > 0 else 0.0
            a = _metrics_step((acc[j, 0], acc[j, 1], acc[j, 2], acc[j, 3], acc[j, 4],
                               acc[j, 5], acc[j, 6], acc[j, 7], acc[j, 8]), k, steps,
                              th[k, c0 + j], T[k, c0 + j], Tp, E[k, c0 + j], target, band, sg,
                              hi[j], lo[j], dt, i0)
            for q in range(9):
                acc[j, q] = a[q]
    for j in range(nr):
        _metrics_row((acc[j, 0], acc[j, 1], acc[j, 2], acc[j, 3], acc[j, 4], acc[j, 5],
                      acc[j, 6], acc[j, 7], acc[j, 8]), th[steps, c0 + j], m, dt, target, out,
                     j)
