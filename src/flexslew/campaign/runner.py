"""Running a campaign: chunks of samples, each one compiled batch call, on threads or Dask.

``run_chunk`` is the unit of work: a plain top-level function of plain data (RunSpecs are
frozen dataclasses, draws are arrays) that returns plain columns, so the same chunk runs
unchanged in a thread of this process, on a ``LocalCluster`` or on a remote Dask cluster.
The client writes each chunk's file as its result arrives (complete or absent), so a lost
worker, a retry or a resume never duplicates nor loses a row.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

from ..errors import CampaignError
from ..metrics import METRIC_KEYS
from .dispersion import PARAMETERS, apply_values, effective, frequency_errors
from .requirements import Requirement, extra_metrics
from .store import Store, schema_for

__all__ = ["run_chunk", "run_campaign", "CampaignRun", "frequency_modes"]


def frequency_modes(names, n_modes) -> list:
    """Modes whose frequency a dispersion touches (1-based): they get a frequency_error column."""
    modes = set()
    for nm in names:
        base, _, idx = nm.partition(".")
        if PARAMETERS[base].family == "frequency":
            modes |= {int(idx)} if idx else set(range(1, n_modes + 1))
    return sorted(modes)


def _run_case(run, samples, keys=METRIC_KEYS):
    """Metrics (n, len(keys)) and errors of one case's samples: one batch call, per sample on
    error. ``keys``: today's ten, then the registered metrics the requirements name, computed
    with the case's metric parameters (``CaseRun.metric_params``)."""
    from ..engine import simulate_batch

    extra = [k for k in keys if k not in METRIC_KEYS]
    kw = dict(reference=run.reference, shaper=run.shaper, duration=run.duration, dt=run.dt,
              residual_after=getattr(run, "residual_after", None),
              active=getattr(run, "active", None))      # the case's appendage loop ([active])
    if extra:
        from .definition import metric_params_of
        kw["metrics"] = extra
        kw["metric_params"] = metric_params_of(run)    # the case's [metrics] values
    n = len(samples)
    vals = np.full((n, len(keys)), np.nan)
    errors = [None] * n
    good = [j for j, s in enumerate(samples) if not isinstance(s, str)]
    for j, s in enumerate(samples):
        if isinstance(s, str):
            errors[j] = s
    if not good:
        return vals, errors
    try:
        br = simulate_batch(run.plant, run.controller, [samples[j] for j in good], **kw)
        groups = [(good, br)]
    except Exception:                     # isolate the failing sample(s)
        groups = []
        for j in good:
            try:
                groups.append(([j], simulate_batch(run.plant, run.controller, [samples[j]],
                                                   **kw)))
            except Exception as exc:
                errors[j] = f"{type(exc).__name__}: {exc}"
    for js, br in groups:
        for pos, j in enumerate(js):
            vals[j] = [br.metrics[k][pos] for k in keys]
            if br.errors[pos] is not None:
                errors[j] = br.errors[pos]
    return vals, errors


def _worker_requirements(requirements) -> list:
    """The requirements parsed in this (worker) process. A metric registered in the client
    but not here (a user's ``register_metric`` runs in the client only: a Dask worker process
    imports flexslew afresh, and nothing a campaign sends it is code) is a CampaignError
    saying so, not a crash in the middle of a chunk."""
    from ..metrics import METRICS
    out = []
    for text in requirements:
        name = str(text).split()[0] if str(text).split() else ""
        if name and name not in METRICS and name.isidentifier():
            import socket
            raise CampaignError(
                f"requirement {text!r}: metric {name!r} is not registered in the worker process "
                f"(pid {os.getpid()} on {socket.gethostname()}); a metric added with "
                f"flexslew.metrics.register_metric exists only in the process that registered "
                f"it: register it in every worker too (e.g. dask worker --preload MODULE, "
                f"MODULE calling register_metric), or run the campaign in-process (no "
                f"--scheduler)")
        out.append(Requirement.parse(text))
    return out


def run_chunk(cases, names, values, seeds, indices, requirements) -> dict:
    """Run one chunk of samples through every case; return its rows as plain columns.

    Parameters (all plain, picklable data)
    ----------
    cases : sequence of (name, RunSpec)
        A case's run may be a ``CaseRun`` (its ``metric_params`` go to ``simulate_batch``).
    names : sequence of str
        Dispersed parameter names (columns of ``values``).
    values : ndarray, shape (n, len(names))
    seeds : ndarray of int64, shape (n,)
        Disturbance / noise seed of each sample.
    indices : ndarray of int64, shape (n,)
        Sample indices.
    requirements : sequence of str

    Returns
    -------
    dict of column name -> list or ndarray, rows ordered by sample then case.
    """
    from .definition import code_fingerprint

    _blas_one_thread_here()
    cols = _run_chunk(cases, names, values, seeds, indices, requirements)
    cols[CODE_KEY] = code_fingerprint()
    return cols


#: Key of the worker's code fingerprint in ``run_chunk``'s result (not a column).
CODE_KEY = "_code_sha256"


def _run_chunk(cases, names, values, seeds, indices, requirements) -> dict:
    names = list(names)
    values = np.asarray(values, dtype=float).reshape(len(indices), len(names))
    reqs = _worker_requirements(requirements)
    keys = tuple(METRIC_KEYS) + extra_metrics(reqs)
    n, C = len(indices), len(cases)
    fmodes = frequency_modes(names, cases[0][1].plant.n_modes)
    per_case = []
    eff0 = [None] * n             # the first case's effective values (its frequency errors)
    for c, (_, run) in enumerate(cases):
        samples = []
        for k in range(n):
            try:
                e = effective(names, values[k], run)
                if c == 0:
                    eff0[k] = e
                samples.append(apply_values(names, values[k], run, int(seeds[k]), e=e))
            except Exception as exc:
                samples.append(f"{type(exc).__name__}: {exc}")
        per_case.append(_run_case(run, samples, keys))
    run0 = cases[0][1]
    ferr = (np.array([frequency_errors(names, values[k], run0) if eff0[k] is None
                      else eff0[k]["frequency_scale"] - 1.0 for k in range(n)])
            if fmodes else np.empty((n, 0)))
    # rows: sample-major, case-minor
    rep = np.repeat(np.arange(n), C)
    cols = {"case": [cases[c][0] for _ in range(n) for c in range(C)],
            "sample": np.asarray(indices, dtype=np.int64)[rep],
            "seed": np.asarray(seeds, dtype=np.int64)[rep]}
    for j, nm in enumerate(names):
        cols[nm] = values[rep, j]
    for m in fmodes:
        cols[f"frequency_error.{m}"] = ferr[rep, m - 1]
    metrics = np.empty((n * C, len(keys)))
    errors = [None] * (n * C)
    for c, (vals, errs) in enumerate(per_case):
        metrics[c::C] = vals
        errors[c::C] = errs
    for i, key in enumerate(keys):
        cols[key] = metrics[:, i].copy()
    passed = np.array([e is None for e in errors], dtype=bool)
    for r in reqs:
        passed &= r.check(cols[r.metric])
    cols["passed"] = passed
    cols["error"] = errors
    return cols


# --- BLAS threads ------------------------------------------------------------------------------

class single_threaded_blas:
    """Limit BLAS to one thread while chunks run in parallel (restored on exit; threadpoolctl).

    The per-sample set-up of the batch engine (``modal_zoh``: small ``expm``/``eig`` calls) is
    ~8x slower with a multi-threaded OpenBLAS than with one thread, and the campaign already
    runs one chunk per core.
    """

    def __enter__(self):
        from threadpoolctl import threadpool_limits

        self._ctl = threadpool_limits(limits=1, user_api="blas")
        return self

    def __exit__(self, *exc):
        self._ctl.restore_original_limits()
        return False


#: The process's thread pools, found once (``threadpool_info()`` scans the loaded libraries
#: again on every call: 2 ms, each chunk); its ``info()`` reads their current thread counts.
_POOLS = None


def _blas_one_thread_here():
    """In a process where BLAS still runs several threads (a Dask worker started without
    OPENBLAS_NUM_THREADS=1), set it to one for good: workers run one chunk per core."""
    global _POOLS
    from threadpoolctl import ThreadpoolController, threadpool_limits

    if _POOLS is None:
        _POOLS = ThreadpoolController()
    if any(p.get("num_threads", 1) > 1 for p in _POOLS.info() if p.get("user_api") == "blas"):
        threadpool_limits(limits=1, user_api="blas")


# --- executors -------------------------------------------------------------------------------

class _Threads:
    """The embedded default: a thread pool in this process (the compiled loop releases the GIL)."""

    label = "in-process threads"

    def __init__(self, workers):
        from concurrent.futures import ThreadPoolExecutor
        self.workers = workers or os.cpu_count() or 1
        self.pool = ThreadPoolExecutor(max_workers=self.workers, thread_name_prefix="flexslew")

    def submit(self, k, fn, *args):
        f = self.pool.submit(fn, *args)
        f.chunk = k
        return f

    def as_completed(self, futures):
        from concurrent.futures import as_completed
        return as_completed(futures)

    def wait_any(self, futures):
        """The finished futures among ``futures`` (blocks until at least one is)."""
        from concurrent.futures import FIRST_COMPLETED, wait
        return wait(futures, return_when=FIRST_COMPLETED).done

    @property
    def window(self):
        return 2 * self.workers + 2

    def result(self, f):
        return f.result()

    def cancel(self, futures):
        for f in futures:
            f.cancel()

    def close(self):
        self.pool.shutdown(wait=False, cancel_futures=True)


#: How long to wait for a scheduler to answer (connect, handshake, client start), s.
CONNECT_TIMEOUT_S = 10.0


def parse_scheduler(address) -> tuple:
    """``(host, port)`` of a ``tcp://HOST:PORT`` scheduler address, or a CampaignError.

    Only plain TCP is accepted: ``tls://`` needs certificates flexslew does not configure,
    ``http(s)://`` is a dashboard, not a scheduler.
    """
    from urllib.parse import urlsplit

    a = str(address).strip()
    shown = a if len(a) <= 80 else a[:77] + "..."
    fix = ("give 'local' or the scheduler's address as printed by 'dask scheduler', e.g. "
           "tcp://127.0.0.1:8786")
    if "://" not in a:
        raise CampaignError(f"--scheduler {shown!r}: not an address; {fix}")
    scheme = a.split("://", 1)[0].lower()
    if scheme in ("http", "https"):
        raise CampaignError(f"--scheduler {shown!r}: an http address is a web page (the Dask "
                            f"dashboard), not a scheduler; {fix}")
    if scheme in ("tls", "ucx", "inproc", "ws", "wss"):
        raise CampaignError(f"--scheduler {shown!r}: the {scheme}:// protocol is not supported "
                            f"by flexslew campaigns (no security or transport options); run the "
                            f"scheduler on tcp:// inside a trusted network, {fix}")
    if scheme != "tcp":
        raise CampaignError(f"--scheduler {shown!r}: unknown protocol {scheme!r}; {fix}")
    try:
        u = urlsplit(a)
        host = u.hostname
    except ValueError as exc:
        raise CampaignError(f"--scheduler {shown!r}: malformed address ({exc}); {fix}") from None
    tail = u.netloc.rsplit("]", 1)[-1]
    port_text = tail.rsplit(":", 1)[1] if ":" in tail else ""
    if port_text and not port_text.isdigit():
        raise CampaignError(f"--scheduler {shown!r}: port {port_text[:20]!r} is not a number; "
                            f"{fix}")
    port = int(port_text) if port_text and len(port_text) <= 6 else (
        None if not port_text else 10 ** 6)
    if u.path not in ("", "/") or u.query or u.fragment or u.username or u.password:
        raise CampaignError(f"--scheduler {shown!r}: a scheduler address is tcp://HOST:PORT "
                            f"only (no path, query or user); {fix}")
    if not host:
        raise CampaignError(f"--scheduler {shown!r}: no host; {fix}")
    if port is None:
        raise CampaignError(f"--scheduler {shown!r}: no port; {fix}")
    if not 1 <= port <= 65535:
        raise CampaignError(f"--scheduler {shown!r}: port {port_text[:20]} is outside "
                            f"1..65535; {fix}")
    return host, port


def probe_scheduler(address, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Check, within ``timeout`` seconds, that a Dask scheduler answers at ``address``.

    A Dask peer sends its handshake as soon as a connection opens, before reading anything:
    one message framed as ``total length, frame count, frame lengths`` (little-endian uint64)
    and the frames. The probe reads that message and checks the framing adds up. Something
    else on the port (an HTTP server, which waits for a request; a silent socket; a text
    banner) is refused here, before the Dask client would read a length from it.
    """
    import socket
    import struct

    host, port = parse_scheduler(address)
    deadline = time.monotonic() + timeout
    hint = "check the port (8786 by default; 8787 is the dashboard)"
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except socket.timeout:
        raise CampaignError(f"--scheduler {address}: no connection within {timeout:g} s; check "
                            f"the host and port, or start one with 'dask scheduler'") from None
    except OSError as exc:
        raise CampaignError(f"--scheduler {address}: cannot connect ({exc.strerror or exc}); "
                            f"start one with 'dask scheduler' and 'dask worker "
                            f"{address}'") from None

    def read(n):
        got = b""
        while len(got) < n:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            sock.settimeout(left)
            try:
                b = sock.recv(n - len(got))
            except socket.timeout:
                break
            except OSError as exc:
                raise CampaignError(f"--scheduler {address}: the connection failed "
                                    f"({exc.strerror or exc}); is a Dask scheduler "
                                    f"listening there?") from None
            if not b:
                break
            got += b
        return got

    try:
        head = read(8)
        if len(head) < 8:
            raise CampaignError(
                f"--scheduler {address}: the port accepts connections but did not answer like "
                f"a Dask scheduler within {timeout:g} s (received {len(head)} bytes); {hint}")
        (total,) = struct.unpack("<Q", head)
        if not 16 <= total <= (1 << 20):
            raise CampaignError(f"--scheduler {address}: the service on this port is not a "
                                f"Dask scheduler (it sent {head!r}); {hint}")
        body = read(total)
        ok = len(body) == total
        if ok:
            (n,) = struct.unpack_from("<Q", body)
            ok = 1 <= n <= 64 and 8 + 8 * n <= total
            if ok:
                lengths = struct.unpack_from(f"<{n}Q", body, 8)
                ok = 8 + 8 * n + sum(lengths) == total
        if not ok:
            raise CampaignError(f"--scheduler {address}: the service on this port did not send "
                                f"a Dask handshake within {timeout:g} s (it sent "
                                f"{(head + body)[:24]!r}...); {hint}")
    finally:
        sock.close()


def _connect(Client, address):
    """``Client(address)`` within the connect timeout (plus slack), in a helper thread so that
    a peer that stalls the handshake cannot hold the campaign; any failure is a CampaignError."""
    import threading

    box = {}

    def attempt():
        try:
            box["client"] = Client(address, timeout=f"{CONNECT_TIMEOUT_S:g}s")
        except BaseException as exc:      # noqa: BLE001 - reported below, whatever it is
            box["error"] = exc

    t = threading.Thread(target=attempt, name="flexslew-dask-connect", daemon=True)
    t.start()
    t.join(CONNECT_TIMEOUT_S + 5.0)
    if t.is_alive():
        raise CampaignError(f"--scheduler {address}: the Dask handshake did not complete within "
                            f"{CONNECT_TIMEOUT_S + 5:g} s; check that a Dask scheduler of the "
                            f"same version listens there")
    if "error" in box:
        exc = box["error"]
        raise CampaignError(f"--scheduler {address}: cannot connect ({type(exc).__name__}: "
                            f"{str(exc)[:200]}); is a Dask scheduler listening there? Start one "
                            f"with 'dask scheduler' and 'dask worker {address}'") from None
    return box["client"]


class _Dask:
    """A Dask cluster: ``"local"`` starts a LocalCluster, else ``tcp://host:port``."""

    def __init__(self, address, workers):
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover - a runtime dependency
            raise CampaignError(f"--scheduler needs dask.distributed ({exc}); "
                                f"pip install 'dask[distributed]'") from None
        self.cluster = None
        self.own_client = True
        if isinstance(address, Client):                     # a client the caller manages
            self.client, self.own_client = address, False
            self.label = f"Dask client {address.scheduler.address}"
        elif address == "local":
            limit = max(4 * (os.cpu_count() or 1), 8)
            if workers is not None and workers > limit:
                raise CampaignError(f"--workers {workers}: a LocalCluster starts one process "
                                    f"per worker; give at most {limit} (4 per core) here, or "
                                    f"use a real cluster for more")
            self.cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1,
                                        threads_per_worker=1, processes=True, host="127.0.0.1",
                                        dashboard_address=None, silence_logs=40)
            self.client = Client(self.cluster)
            self.label = f"Dask LocalCluster ({len(self.cluster.workers)} workers)"
        else:
            probe_scheduler(address)
            self.client = _connect(Client, address)
            self.label = f"Dask cluster {address}"
        self.token = os.urandom(4).hex()

    def submit(self, k, fn, *args):
        f = self.client.submit(fn, *args, key=f"flexslew-chunk-{k:06d}-{self.token}",
                               retries=3, pure=False)
        f.chunk = k
        return f

    def as_completed(self, futures):
        from distributed import as_completed
        return as_completed(futures)

    def wait_any(self, futures):
        from distributed import wait
        return wait(list(futures), return_when="FIRST_COMPLETED").done

    @property
    def window(self):
        try:
            n = sum(self.client.nthreads().values())
        except Exception:
            n = 0
        return 2 * max(n, 4) + 2

    def result(self, f):
        return f.result()

    def cancel(self, futures):
        try:
            self.client.cancel(list(futures))
        except Exception:
            pass

    def close(self):
        try:
            if self.own_client:
                self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()


def _executor(scheduler, workers):
    if scheduler in (None, "", "threads", "embedded"):
        return _Threads(workers)
    return _Dask(scheduler, workers)


def check_scheduler(scheduler) -> None:
    """Refuse a malformed ``--scheduler`` before any work (the connection is tried later)."""
    if scheduler in (None, "", "threads", "embedded", "local") or not isinstance(scheduler,
                                                                                  str):
        return
    parse_scheduler(scheduler)


# --- progress ----------------------------------------------------------------------------------

class _Progress:
    """A Rich progress display on stderr, started before the draws (so the first second shows
    something): a "checking draws" bar, then the samples bar."""

    def __init__(self, enabled, label):
        self.p = None
        self.task = None
        if not enabled:
            return
        from rich.console import Console
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                                   TimeElapsedColumn, TimeRemainingColumn)

        class Rate(TextColumn):
            def render(self, task):
                from rich.text import Text
                sp = task.finished_speed or task.speed
                return Text(f"{sp:,.0f} samples/s" if sp else "… samples/s")

        self.p = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                          Rate(""), TimeElapsedColumn(), TextColumn("ETA"),
                          TimeRemainingColumn(), console=Console(stderr=True), transient=False)
        self.p.start()
        self.label = label

    def stage(self, description, total, done=0):
        if self.p is not None:
            from rich.markup import escape   # "campaign [threads]" is text, not a style tag
            if self.task is not None:
                self.p.stop_task(self.task)
            self.task = self.p.add_task(escape(description), total=total, completed=done)

    def advance(self, n):
        if self.p is not None and self.task is not None:
            self.p.advance(self.task, n)

    def close(self):
        if self.p is not None:
            self.p.stop()


# --- the collector -----------------------------------------------------------------------------

class _start_up_objects_frozen:
    """Keep the cyclic garbage collector off the objects that exist when the run starts.

    By then the process holds some 250 000 objects (NumPy, SciPy, Numba, pyarrow, the
    scenario), none of them garbage; every full collection during the run (one each time the
    objects surviving collections grow by a quarter: the report's imports, pyarrow's pandas)
    walked all of them again. ``gc.freeze()`` moves them to the collector's permanent
    generation for the ``with`` body and ``gc.unfreeze()`` gives them back, so that the
    process is as before afterwards. Nothing is done when the caller has frozen objects
    itself (``gc.get_freeze_count()`` not 0: their freeze is theirs to undo), or when the
    collector is off.
    """

    def __enter__(self):
        import gc
        self.active = gc.isenabled() and gc.get_freeze_count() == 0
        if self.active:
            gc.freeze()
        return self

    def refreeze(self):
        """Freeze again (after the report's imports: long-lived objects too)."""
        if self.active:
            import gc
            gc.freeze()

    def __exit__(self, *exc):
        if self.active:
            import gc
            gc.unfreeze()
        return False


# --- the campaign ------------------------------------------------------------------------------

def _preload_report() -> None:
    """Import what the report needs (matplotlib, about 0.3 s of CPU) while the first chunks
    run, instead of after the last one: the chunks run on every core, the report on one.
    A failure here is left to the report itself, which raises it where it always did."""
    try:
        from .report import preload
        preload()
    except Exception:             # noqa: BLE001 - reported by write_report, not here
        pass


class _EarlyChunks:
    """The first chunks of a fresh in-process campaign, started before ``validate``.

    Between the scenario's loading and the first chunk the command works on one core
    (``validate`` draws and checks every sample, the manifest is built and checked, the
    directory made and locked, pyarrow imported): about 0.5 s in which the other core was
    idle. Two chunks per worker thread start at once instead (one would be done before the
    run loop takes over on a quiet machine), on draws checked as
    ``validate`` checks them (``Campaign.checked_draws``: no sample the full check would
    refuse is ever run). Their results are plain data held in their futures; nothing is
    written until the directory is locked, and the rows are those of the same chunks run
    later (``run_chunk`` is a pure function of its arguments). If the campaign is refused
    before the directory is locked, the chunks are dropped (``discard``).
    """

    def __init__(self, ex, blas, futures):
        self.ex, self.blas, self.futures = ex, blas, futures
        self.t = time.perf_counter()      # when they started (the run's timing starts here)
        self.c = time.process_time()
        self.chunks = {f.chunk for f in futures}
        self.taken = False              # set when the run collects them

    @classmethod
    def start(cls, campaign, workers):
        """Start them, or return None (an invalid first sample: ``validate`` reports it)."""
        n = min(campaign.n_chunks, 2 * (workers or os.cpu_count() or 1))
        try:
            draws = [(k, *campaign.checked_draws(_indices(campaign, k))) for k in range(n)]
        except CampaignError:
            return None
        names = campaign.dispersion.names
        reqs = [str(r) for r in campaign.requirements]
        blas = single_threaded_blas().__enter__()
        try:
            ex = _Threads(workers)
        except BaseException:
            blas.__exit__(None, None, None)
            raise
        futures = [ex.submit(k, run_chunk, campaign.cases, names, values, seeds,
                             _indices(campaign, k), reqs) for k, values, seeds in draws]
        return cls(ex, blas, futures)

    def discard(self):
        self.ex.cancel(self.futures)
        self.ex.close()
        self.blas.__exit__(None, None, None)


def _indices(campaign, k):
    r = campaign.chunk_range(k)
    return np.arange(r.start, r.stop, dtype=np.int64)


@dataclass
class CampaignRun:
    """What ``run_campaign`` did: where, how, the timings (s), and notes (chunks re-run)."""

    out: object
    summary: dict
    executor: str
    chunks_run: int
    chunks_reused: int
    timings: dict
    notes: list = None
    error_rows: int = 0
    rows: int = 0
    #: the same phases as ``timings`` in CPU seconds of this process (all its threads)
    cpu_timings: dict = None


def _memory_limit() -> int:
    """A third of this machine's physical memory, bytes (the results table, its Parquet copy
    and the report's arrays are held at once)."""
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 3
    except (ValueError, OSError, AttributeError):      # pragma: no cover - non-POSIX
        return 4 << 30


def _gb(n) -> str:
    return f"{n / 1e9:,.3g} GB" if n < 1e12 else f"{n / 1e12:,.3g} TB"


def check_resources(campaign, workers=None) -> None:
    """Refuse, before any draw, a campaign whose results would not fit in memory."""
    need = campaign.memory_estimate()
    limit = _memory_limit()
    if need > limit:
        rows = campaign.samples * len(campaign.cases)
        raise CampaignError(
            f"--samples {campaign.samples:,}: the results table would take about {_gb(need)} "
            f"of memory ({rows:,} rows x {campaign.result_columns()} columns x 8 bytes), over "
            f"the limit of {_gb(limit)} (a third of this machine's memory); run fewer samples, "
            f"or split the campaign into several runs with different --seed")
    if workers is not None:
        from .._validate import as_int
        as_int("--workers", workers, error=CampaignError, lo=1, hi=MAX_WORKERS,
               hint=f"give 1..{MAX_WORKERS} threads or LocalCluster workers")


#: Most threads / LocalCluster workers a campaign starts.
MAX_WORKERS = 1024


def run_campaign(campaign, out, *, scheduler=None, workers=None, resume=False,
                 progress=False, on_chunk=None, report=True, log=None) -> CampaignRun:
    """Run (or finish, with ``resume``) a campaign into the directory ``out``.

    Parameters
    ----------
    campaign : Campaign
    out : path
    scheduler : None, "local", "tcp://host:port" or a distributed.Client
        None: threads in this process; "local": a Dask LocalCluster; an address: that cluster;
        a Client: its cluster (left open).
    workers : int, optional
        Threads (embedded) or LocalCluster workers; default the number of cores.
    resume : bool
        Finish the campaign already in ``out`` (refused if its manifest differs). Every chunk
        file is verified (campaign id, chunk index, rows' SHA-256); a bad one runs again.
    progress : bool
        Show a Rich progress bar on stderr (the draws too).
    on_chunk : callable(k, samples_done), optional
        Called after each chunk file is written (tests use it to interrupt).
    report : bool
        Write summary.json, the figures and summary.html at the end.
    log : callable(str), optional
        Receives warnings as they happen (a chunk re-run on resume); also in ``.notes``.

    Every bad dispersion is refused (CampaignError) before any work starts; the directory is
    held with an exclusive lock for the whole run.
    """
    t0 = time.perf_counter()
    c0 = time.process_time()
    check_scheduler(scheduler)
    check_resources(campaign, workers)
    if isinstance(scheduler, str) and scheduler not in ("", "threads", "embedded", "local"):
        probe_scheduler(scheduler)        # a dead or foreign address fails before any file
    if log is not None:
        for msg in campaign.requirement_warnings():
            log(msg)
    bar = _Progress(progress, "")
    early = None
    try:
        if not resume and scheduler in (None, "", "threads", "embedded"):
            early = _EarlyChunks.start(campaign, workers)
        bar.stage("checking draws", campaign.samples)
        campaign.validate(progress=bar.advance, keep=False)   # before any file or directory
        t_draw = time.perf_counter() - t0
        c_draw = time.process_time() - c0
        # the manifest must rebuild this campaign exactly (replay and resume rely on it):
        # checked before the directory is made
        from .manifest import campaign_from_manifest
        campaign_from_manifest(campaign.manifest(), "campaign.json (to be written)")
        store = Store(out, create=not resume)       # --resume needs the directory
        with store.dir.lock("flexslew campaign" + (" --resume" if resume else "")), \
                _start_up_objects_frozen() as frozen:
            return _run_locked(campaign, store, scheduler, workers, resume, bar, on_chunk,
                               report, log, (t0, c0), (t_draw, c_draw), frozen, early)
    finally:
        if early is not None and not early.taken:   # refused before the run: drop them
            early.discard()
        bar.close()


def _run_locked(campaign, store, scheduler, workers, resume, bar, on_chunk, report, log, start,
                draw, frozen=None, early=None):
    (t0, c0), (t_draw, c_draw) = start, draw
    manifest = store.prepare(campaign, resume=resume)
    cid = manifest["campaign_id"]
    names = campaign.dispersion.names
    reqs = [str(r) for r in campaign.requirements]
    fmodes = frequency_modes(names, campaign.cases[0][1].plant.n_modes)
    schema = schema_for(names, fmodes, campaign.metric_keys)
    done = store.verify_chunks(campaign, schema, cid, log=log) if resume else set()
    todo = [k for k in range(campaign.n_chunks) if k not in done]
    done_samples = sum(len(campaign.chunk_range(k)) for k in done)
    from .definition import code_fingerprint
    fingerprint = code_fingerprint()
    t1 = time.perf_counter()
    c1 = time.process_time()
    c_start = 0.0
    if todo:
        import pyarrow as pa
        blas = early.blas if early is not None else single_threaded_blas().__enter__()
        ex = None
        pending = set()
        try:
            if early is not None:         # the first chunks already run (_EarlyChunks)
                early.taken = True
                ex, pending = early.ex, set(early.futures)
            else:
                ex = _executor(scheduler, workers)
            t_start = time.perf_counter() - t1
            c_start = time.process_time() - c1
            label = ex.label
            preload = report        # the report's imports, while the first chunks run
            bar.stage(f"campaign [{label}]", campaign.samples, done_samples)
            # a bounded window of chunks in flight: draws are made as chunks are submitted,
            # so memory stays bounded and the first rows arrive at once, whatever the size
            queue = [k for k in reversed(todo) if early is None or k not in early.chunks]
            window = ex.window
            while queue or pending:
                while queue and len(pending) < window:
                    k = queue.pop()
                    idx = _indices(campaign, k)
                    values, seeds = campaign.draws(idx)     # pure function of the indices
                    f = ex.submit(k, run_chunk, campaign.cases, names, values, seeds, idx,
                                  reqs)
                    pending.add(f)
                if preload:
                    preload = False
                    _preload_report()
                    if frozen is not None:
                        frozen.refreeze()
                for f in sorted(ex.wait_any(pending), key=lambda f: f.chunk):
                    pending.discard(f)
                    k = f.chunk
                    try:
                        cols = ex.result(f)
                    except CampaignError as exc:      # the worker refused the chunk's input
                        raise CampaignError(
                            f"chunk {k} (samples {campaign.chunk_range(k).start}.."
                            f"{campaign.chunk_range(k).stop - 1}): {exc}") from None
                    except Exception as exc:
                        raise CampaignError(
                            f"chunk {k} (samples {campaign.chunk_range(k).start}.."
                            f"{campaign.chunk_range(k).stop - 1}) failed: "
                            f"{type(exc).__name__}: {exc}; the finished chunks are saved, "
                            f"finish with --resume") from exc
                    code = cols.pop(CODE_KEY, None)
                    if code != fingerprint:
                        raise CampaignError(
                            f"chunk {k} ran on a worker with other flexslew code (sources "
                            f"sha256 {str(code)[:12]}..., this process {fingerprint[:12]}...): "
                            f"rows would not be reproducible; install the same flexslew on "
                            f"every worker")
                    store.write_chunk(k, pa.table(cols, schema=schema), cid)
                    n = len(campaign.chunk_range(k))
                    done_samples += n
                    bar.advance(n)
                    if on_chunk is not None:
                        on_chunk(k, done_samples)
        except BaseException:
            if ex is not None:
                ex.cancel([f for f in pending if not f.done()])
            raise
        finally:
            if ex is not None:
                ex.close()
            blas.__exit__(None, None, None)
    else:
        label = "nothing to run"
        t_start = 0.0
    t_run = time.perf_counter() - t1 - t_start
    c_run = time.process_time() - c1 - c_start
    # the run from its first chunk: with early chunks (started before validate) it began
    # before t1; samples per second are campaign.samples / this
    early_ran = early is not None and early.taken
    t_chunks = time.perf_counter() - early.t if early_ran else t_run
    c_chunks = time.process_time() - early.c if early_ran else c_run
    table = store.finalize(campaign, schema, cid)
    summary = {}
    t2 = time.perf_counter()
    c2 = time.process_time()
    if report:
        from .report import write_report
        summary = write_report(store, campaign, table)
    t_report = time.perf_counter() - t2
    c_report = time.process_time() - c2
    errors = table.column("error").null_count
    return CampaignRun(out=store.root, summary=summary, executor=label,
                       chunks_run=len(todo), chunks_reused=len(done),
                       timings={"draws_and_checks": t_draw, "executor_start": t_start,
                                "run": t_run, "run_from_first_chunk": t_chunks,
                                "report": t_report, "total": time.perf_counter() - t0},
                       cpu_timings={"draws_and_checks": c_draw, "executor_start": c_start,
                                    "run": c_run, "run_from_first_chunk": c_chunks,
                                    "report": c_report,
                                    "total": time.process_time() - c0},
                       notes=list(store.notes), rows=table.num_rows,
                       error_rows=table.num_rows - errors)
