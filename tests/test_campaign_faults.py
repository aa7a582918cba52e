"""Fault injection on campaigns (flexslew.campaign, flexslew campaign): kill, interrupt,
read-only and full disks, damaged and foreign chunks, damaged manifests, concurrent runs,
planted symlinks, bad scheduler addresses and huge numbers.

Every fault ends in one of two ways, checked here: the campaign finishes with every sample
present exactly once and bit-identical to an undisturbed run (the Parquet tables compared
column by column, floats as their IEEE bits), or it is refused with exit status 2 and an
``error:`` line naming the file; and a sentinel file outside the directory keeps its content
and mtime. Campaigns are small (8 samples, 2 s at dt = 10 ms, chunks of 2) to keep the suite
within a few tens of seconds.
"""

import errno
import json
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from flexslew.campaign import read_results, replay, run_campaign
from flexslew.campaign.store import CHUNK_META
from flexslew.errors import CampaignError, FlexslewError, OutputError
from campaign_bits import as_bits  # noqa: E402  (tests/campaign_bits.py)

# The campaign of this suite; the subprocesses execute the same source.
CAMPAIGN_SRC = textwrap.dedent('''
    from flexslew import FlexibleSpacecraft, PIDAntiWindup, Uncertainty
    from flexslew.campaign import Campaign
    from flexslew.scenario import RunSpec

    def small(n=8, chunk=2, seed=4):
        run = RunSpec(plant=FlexibleSpacecraft.paper(), controller=PIDAntiWindup(),
                      uncertainty=Uncertainty.paper(), duration=2.0, dt=0.01)
        disp = {"stiffness_scale.1": {"dist": "uniform", "low": 0.6, "high": 1.4},
                "disturbance_amplitude_Nm": {"dist": "choice", "values": [0.05, 0.1]}}
        return Campaign.from_table([("pid", run)], {"dispersions": disp, "requirements":
                                   ["final_error_deg <= 50", "peak_energy <= 2e-3"]},
                                   samples=n, chunk_size=chunk, seed=seed)
''')
_ns: dict = {}
exec(CAMPAIGN_SRC, _ns)
small = _ns["small"]

WORKER = CAMPAIGN_SRC + textwrap.dedent('''
    import os, sys, time
    from flexslew.campaign import run_campaign
    marker, out, mode = sys.argv[1], sys.argv[2], sys.argv[3]

    def hook(k, done):
        # after the second chunk file is written: say so, then wait (killed, interrupted,
        # or released by the file marker + ".go")
        if done == 4 and not os.path.exists(marker):
            with open(marker, "w") as fh:
                fh.write(str(os.getpid()))
            t = time.monotonic()
            while time.monotonic() - t < 60 and not os.path.exists(marker + ".go"):
                time.sleep(0.05)

    try:
        run_campaign(small(), out, workers=1, on_chunk=hook, report=False)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        sys.exit(130)
''')




@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    """The undisturbed run: its directory and its rows as bits."""
    out = tmp_path_factory.mktemp("ref") / "c"
    run_campaign(small(), out, workers=1, report=False)
    return out, as_bits(pq.read_table(out / "results.parquet"))


@pytest.fixture
def sentinel(tmp_path):
    """A file and a directory outside the campaign directory; checked unchanged at the end."""
    d = tmp_path / "victim"
    d.mkdir()
    f = d / "file"
    f.write_bytes(b"precious")
    os.utime(f, (1_000_000_000, 1_000_000_000))
    yield d, f
    assert f.read_bytes() == b"precious"
    assert os.stat(f).st_mtime == 1_000_000_000
    assert sorted(p.name for p in d.iterdir()) == ["file"]


def copy_partial(ref_out, dst):
    """The reference directory without results.parquet (a campaign to resume)."""
    shutil.copytree(ref_out, dst, ignore=shutil.ignore_patterns(".lock"))
    (dst / "results.parquet").unlink()
    return dst


def assert_same(out, ref_bits):
    t = pq.read_table(out / "results.parquet")
    # every sample exactly once, bit for bit the undisturbed run
    assert sorted(t.column("sample").to_pylist()) == list(range(8))
    assert as_bits(t) == ref_bits


def cli(args, capsys, monkeypatch):
    """``flexslew ARGS`` in this process: (exit status, stderr)."""
    from flexslew.cli import main
    monkeypatch.setattr(sys, "argv", ["flexslew", *map(str, args)])
    with pytest.raises(SystemExit) as e:
        main()
    return e.value.code, capsys.readouterr().err


def error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def spawn(tmp_path, out):
    marker = tmp_path / "marker"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    p = subprocess.Popen([sys.executable, "-c", WORKER, str(marker), str(out), "x"], env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t = time.monotonic()
    while not marker.exists():
        if p.poll() is not None or time.monotonic() - t > 90:
            p.kill()
            raise AssertionError(f"worker ended early: {p.communicate()}")
        time.sleep(0.05)
    return p, marker


# --- kill, interrupt, concurrent ----------------------------------------------------------------

def test_sigkill_mid_run_then_resume(ref, tmp_path):
    out = tmp_path / "c"
    p, _ = spawn(tmp_path, out)
    p.send_signal(signal.SIGKILL)
    p.communicate(timeout=30)
    assert not (out / "results.parquet").exists()
    # the lock died with the process; the two written chunks are verified and kept
    res = run_campaign(small(), out, resume=True, workers=1, report=False)
    assert res.chunks_reused == 2 and res.chunks_run == 2
    assert_same(out, ref[1])


def test_sigint_mid_run_then_resume(ref, tmp_path):
    out = tmp_path / "c"
    p, _ = spawn(tmp_path, out)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 130 and "interrupted" in err
    res = run_campaign(small(), out, resume=True, workers=1, report=False)
    assert res.chunks_reused == 2
    assert_same(out, ref[1])


def test_concurrent_run_is_refused_naming_the_holder(ref, tmp_path):
    out = tmp_path / "c"
    p, marker = spawn(tmp_path, out)
    try:
        for resume in (True, False):
            with pytest.raises(OutputError, match=f"in use by another flexslew job.*{p.pid}"):
                run_campaign(small(), out, resume=resume, workers=1, report=False)
    finally:
        (tmp_path / "marker.go").write_text("go")
    p.communicate(timeout=60)
    assert p.returncode == 0
    assert_same(out, ref[1])


# --- disk full, read-only, unwritable places ----------------------------------------------------

def _fail_writes_under(monkeypatch, root, code, after=0):
    """os.write raises OSError(code) for files under ``root`` after ``after`` good writes."""
    real = os.write
    count = [0]

    def fake(fd, data):
        try:
            path = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            path = ""
        if path.startswith(str(root)):
            count[0] += 1
            if count[0] > after:
                raise OSError(code, os.strerror(code))
        return real(fd, data)

    monkeypatch.setattr(os, "write", fake)


@pytest.mark.parametrize("after", [0, 2])
def test_disk_full_then_resume(ref, tmp_path, monkeypatch, sentinel, after):
    # after = 0: the manifest cannot be written; after = 2: the manifest and one chunk are
    out = tmp_path / "c"
    out.mkdir()
    with monkeypatch.context() as m:
        _fail_writes_under(m, out, errno.ENOSPC, after)
        with pytest.raises(OutputError, match="disk is full") as e:
            run_campaign(small(), out, workers=1, report=False)
    assert str(out) in str(e.value) and "\n" not in str(e.value)
    # no temporary file is left behind, and the campaign finishes once there is space
    assert not [p for p in out.rglob(".*.tmp")]
    if (out / "campaign.json").exists():
        run_campaign(small(), out, resume=True, workers=1, report=False)
    else:
        run_campaign(small(), out, workers=1, report=False)
    assert_same(out, ref[1])


def test_read_only_directory(ref, tmp_path, monkeypatch, capsys):
    out = copy_partial(ref[0], tmp_path / "c")
    with monkeypatch.context() as m:
        _fail_writes_under(m, out, errno.EROFS)
        with pytest.raises(OutputError, match="not writable"):
            run_campaign(small(), out, resume=True, workers=1, report=False)
    if os.geteuid() != 0:                  # a real read-only directory (root ignores modes)
        os.chmod(out, 0o555)
        try:
            with pytest.raises(OutputError):
                run_campaign(small(), out, resume=True, workers=1, report=False)
        finally:
            os.chmod(out, 0o755)
    run_campaign(small(), out, resume=True, workers=1, report=False)
    assert_same(out, ref[1])


@pytest.mark.parametrize("where", ["proc", "under-a-file", "replay-missing"])
def test_unwritable_places_are_one_line_errors(tmp_path, capsys, monkeypatch, where):
    f = tmp_path / "file"
    f.write_text("x")
    if where == "proc":
        args = ["campaign", "pid-awc", "--samples", "2", "--duration", "1", "--out",
                "/proc/flexslew-nope/c"]
    elif where == "under-a-file":
        args = ["campaign", "pid-awc", "--samples", "2", "--duration", "1", "--out",
                str(f / "c")]
    else:
        args = ["campaign", "replay", str(tmp_path / "missing" / "c"), "0"]
    code, err = cli(args, capsys, monkeypatch)
    assert code == 2
    line = error_line(err)
    assert ("/proc/flexslew-nope" in line or str(f) in line or "missing" in line), line


# --- damaged, foreign, duplicated chunks --------------------------------------------------------

def _edit_float(path):
    t = pq.read_table(path)
    meta = t.schema.metadata
    pe = t.column("peak_energy").to_numpy().copy()
    pe[0] = np.nextafter(pe[0], np.inf)           # one ulp: a change rounding cannot show
    t = t.set_column(t.column_names.index("peak_energy"), "peak_energy", pa.array(pe))
    pq.write_table(t.replace_schema_metadata(meta), path)


@pytest.mark.parametrize("fault, why", [
    ("truncated", "not a readable Parquet"),
    ("garbage", "not a readable Parquet"),
    ("duplicate", "holds chunk 0, not chunk 2"),
    ("other-seed", "belongs to another campaign"),
    ("edited-float", "do not match their SHA-256"),
    ("foreign-parquet", "no flexslew chunk metadata"),
    ("symlink", "symbolic link"),
    ("huge", "more than this chunk's rows can take"),
])
def test_bad_chunk_is_rerun(ref, tmp_path, sentinel, fault, why):
    out = copy_partial(ref[0], tmp_path / "c")
    victim = sentinel[1]
    chunk = out / "results" / "chunk-000002.parquet"
    if fault == "truncated":
        chunk.write_bytes(chunk.read_bytes()[: chunk.stat().st_size // 2])
    elif fault == "garbage":
        chunk.write_bytes(b"\0" * 100)
    elif fault == "duplicate":
        shutil.copy(out / "results" / "chunk-000000.parquet", chunk)
    elif fault == "other-seed":
        other = tmp_path / "other"
        run_campaign(small(seed=5), other, workers=1, report=False)
        shutil.copy(other / "results" / "chunk-000002.parquet", chunk)
    elif fault == "edited-float":
        _edit_float(chunk)
    elif fault == "foreign-parquet":
        pq.write_table(pq.read_table(chunk).replace_schema_metadata(None), chunk)
    elif fault == "symlink":
        chunk.unlink()
        chunk.symlink_to(victim)
    elif fault == "huge":                          # 1 GB (sparse): never read into memory
        with open(chunk, "r+b") as fh:
            fh.truncate(1 << 30)
    notes = []
    res = run_campaign(small(), out, resume=True, workers=1, report=False, log=notes.append)
    assert res.chunks_run == 1 and res.chunks_reused == 3
    assert len(notes) == 1 and "chunk-000002.parquet" in notes[0] and why in notes[0], notes
    assert_same(out, ref[1])
    assert not (out / "results" / "chunk-000002.parquet").is_symlink()


def test_foreign_file_in_results_is_refused(ref, tmp_path, capsys, monkeypatch, sentinel):
    out = copy_partial(ref[0], tmp_path / "c")
    for name in ("notes.txt", "chunk-000099.parquet"):
        stray = out / "results" / name
        stray.write_text("mine")
        with pytest.raises(CampaignError, match=f"{name}: is not a chunk of this campaign"):
            run_campaign(small(), out, resume=True, workers=1, report=False)
        assert stray.read_text() == "mine"                # never deleted
        stray.unlink()
    (out / "results" / "link").symlink_to(sentinel[1])
    with pytest.raises(CampaignError, match="link: is not a chunk"):
        run_campaign(small(), out, resume=True, workers=1, report=False)
    (out / "results" / "link").unlink()
    run_campaign(small(), out, resume=True, workers=1, report=False)
    assert_same(out, ref[1])


def test_chunk_metadata_is_recorded(ref):
    # truth: the metadata names this campaign and the chunk, and the checksum is of the rows
    from flexslew.campaign.store import rows_sha256
    m = json.loads((ref[0] / "campaign.json").read_text())
    for k in range(4):
        t = pq.read_table(ref[0] / "results" / f"chunk-{k:06d}.parquet")
        meta = {a.decode(): b.decode() for a, b in t.schema.metadata.items()}
        assert meta[CHUNK_META[0]] == m["campaign_id"] == small().identity
        assert meta[CHUNK_META[1]] == str(k)
        assert meta[CHUNK_META[2]] == rows_sha256(t.replace_schema_metadata(None))
    assert small(seed=5).identity != small().identity
    assert small(chunk=4).identity != small().identity


# --- the manifest -------------------------------------------------------------------------------

@pytest.mark.parametrize("damage", ["truncated", "empty", "foreign", "edited", "symlink",
                                    "code-in-controller", "huge"])
def test_damaged_manifest_is_refused(ref, tmp_path, sentinel, damage):
    out = copy_partial(ref[0], tmp_path / "c")
    man = out / "campaign.json"
    text = man.read_text()
    if damage == "truncated":
        man.write_text(text[: len(text) // 2])
    elif damage == "empty":
        man.write_text("")
    elif damage == "foreign":
        man.write_text(json.dumps({"name": "something else", "cases": []}))
    elif damage == "edited":
        man.write_text(text.replace('"kp": 0.675', '"kp": 0.7'))
    elif damage == "symlink":
        man.unlink()
        man.symlink_to(sentinel[1])
    elif damage == "huge":                          # 1 GB (sparse): refused unread
        with open(man, "r+b") as fh:
            fh.truncate(1 << 30)
    elif damage == "code-in-controller":
        # a forged manifest (its id recomputed) naming a callable instead of a controller
        from flexslew.campaign.manifest import campaign_id
        m = json.loads(text)
        m["cases"][0]["run"]["controller"]["type"] = "os.system"
        m["campaign_id"] = campaign_id(m)
        man.write_text(json.dumps(m))
    before = sorted(p.name for p in (out / "results").iterdir())
    for call in (lambda: run_campaign(small(), out, resume=True, workers=1, report=False),
                 lambda: replay(out, 1)):
        with pytest.raises(CampaignError) as e:
            call()
        msg = str(e.value)
        assert "campaign.json" in msg and "new --out" in msg, msg
    assert sorted(p.name for p in (out / "results").iterdir()) == before


def test_manifest_rebuilds_the_campaign_exactly(ref):
    # truth: the campaign rebuilt from campaign.json (data only) has the same manifest and id,
    # and its replay of a sample equals the stored row bit for bit
    from flexslew.campaign.store import Store
    camp = Store(ref[0], create=False).load_campaign()
    assert camp.manifest() == small().manifest()
    assert replay(ref[0], 5, figure=False)["identical"] is True


def test_no_pickle_anywhere_in_the_campaign_code():
    import flexslew.campaign as fc
    from pathlib import Path
    root = Path(fc.__file__).parent
    for p in [*root.glob("*.py"), root.parent / "cli" / "campaign.py"]:
        src = p.read_text()
        assert "import pickle" not in src and "pickle.load" not in src, p


# --- symlinks planted as directories and outputs ------------------------------------------------

def test_symlinked_figures_results_and_outputs(ref, tmp_path, sentinel, capsys, monkeypatch):
    vdir, victim = sentinel
    # figures -> a directory outside: refused before any work
    out = copy_partial(ref[0], tmp_path / "c")
    shutil.rmtree(out / "figures")
    (out / "figures").symlink_to(vdir)
    code, err = cli(["campaign", "replay", str(out), "1"], capsys, monkeypatch)
    assert code == 2 and "figures" in error_line(err)
    with pytest.raises(OutputError, match="figures: is a symbolic link"):
        run_campaign(small(), out, resume=True, workers=1)
    (out / "figures").unlink()
    # results -> a directory outside: refused
    out2 = tmp_path / "c2"
    out2.mkdir()
    (out2 / "results").symlink_to(vdir)
    with pytest.raises(FlexslewError, match="results"):
        run_campaign(small(), out2, workers=1, report=False)
    # outputs planted as links to a file outside: replaced, the file untouched
    for name in ("results.parquet", "summary.json", "summary.html"):
        (out / name).unlink(missing_ok=True)
        (out / name).symlink_to(victim)
    run_campaign(small(), out, resume=True, workers=1)
    assert not (out / "summary.json").is_symlink()
    assert_same(out, ref[1])
    assert as_bits(read_results(out)) == ref[1]


# --- scheduler addresses ------------------------------------------------------------------------

@pytest.mark.parametrize("addr, what", [
    ("tcp://[::1", "malformed"), ("tls://127.0.0.1:8786", "not supported"),
    ("http://127.0.0.1:8787", "dashboard"), ("tcp://127.0.0.1:70000", "port"),
    ("tcp://127.0.0.1", "no port"), ("127.0.0.1:8786", "not an address"),
    ("tcp://127.0.0.1:0", "outside 1..65535"), ("tcp://h:1/x?y", "no path"),
])
def test_bad_scheduler_address_refused_up_front(tmp_path, capsys, monkeypatch, addr, what):
    out = tmp_path / "c"
    code, err = cli(["campaign", "pid-awc", "--samples", "2", "--duration", "1", "--out", out,
                     "--scheduler", addr], capsys, monkeypatch)
    assert code == 2 and "--scheduler" in error_line(err) and what in err, err
    assert not out.exists()


def _server(behaviour):
    """A loopback TCP server in a thread: 'silent' accepts and never answers; 'http' answers
    an HTTP error at once (as a web server does to a Dask handshake)."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    conns = []

    def loop():
        while True:
            try:
                c, _ = srv.accept()
            except OSError:
                return
            conns.append(c)
            if behaviour == "http":
                c.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
            elif behaviour == "stall":       # a Dask-framed handshake cut one byte short
                c.sendall(struct.pack("<QQQ", 58, 1, 42) + b"x" * 41)

    threading.Thread(target=loop, daemon=True).start()
    return srv, conns, f"tcp://127.0.0.1:{srv.getsockname()[1]}"


def test_silent_scheduler_gives_up_within_the_timeout(tmp_path):
    from flexslew.campaign.runner import CONNECT_TIMEOUT_S
    srv, conns, addr = _server("silent")
    try:
        t = time.monotonic()
        with pytest.raises(CampaignError, match="did not answer like a Dask scheduler"):
            run_campaign(small(n=2), tmp_path / "c", scheduler=addr, report=False)
        took = time.monotonic() - t
    finally:
        srv.close()
        for c in conns:
            c.close()
    # a bound on hanging, not a speed claim: the stated timeout plus slack
    assert took < CONNECT_TIMEOUT_S + 10
    assert not (tmp_path / "c").exists()


def test_http_server_is_not_a_scheduler(tmp_path):
    from http.server import BaseHTTPRequestHandler, HTTPServer

    from flexslew.campaign.runner import probe_scheduler
    srv, conns, addr = _server("http")
    try:
        with pytest.raises(CampaignError, match="not a Dask scheduler.*HTTP"):
            run_campaign(small(n=2), tmp_path / "c", scheduler=addr, report=False)
    finally:
        srv.close()
    # a real web server waits for a request: refused at the (here shortened) timeout
    httpd = HTTPServer(("127.0.0.1", 0), BaseHTTPRequestHandler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    try:
        with pytest.raises(CampaignError, match="did not answer"):
            probe_scheduler(f"tcp://127.0.0.1:{httpd.server_address[1]}", timeout=1.0)
    finally:
        httpd.shutdown()
    srv, conns, addr = _server("stall")
    try:
        with pytest.raises(CampaignError, match="did not send a Dask handshake"):
            probe_scheduler(addr, timeout=1.0)
    finally:
        srv.close()
    with socket.socket() as s:                     # a closed port: refused at once
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(CampaignError, match="cannot connect"):
        probe_scheduler(f"tcp://127.0.0.1:{port}")


# --- numbers where they enter -------------------------------------------------------------------

@pytest.mark.parametrize("option, value, what", [
    ("--samples", "1e12", "whole number"), ("--samples", "0", ">= 1"),
    ("--samples", "10000000000", "memory"), ("--samples", "9" * 5000, "5000 digits"),
    ("--seed", "9" * 5000, "5000 digits"), ("--seed", "-1", "whole number"),
    ("--chunk-size", "9" * 5000, "5000 digits"), ("--chunk-size", "1000001", "<= 100,000"),
    ("--workers", "9" * 5000, "5000 digits"), ("--workers", "0", ">= 1"),
])
def test_numbers_checked_where_they_enter(tmp_path, capsys, monkeypatch, option, value, what):
    out = tmp_path / "c"
    t = time.monotonic()
    code, err = cli(["campaign", "pid-awc", "--duration", "1", "--out", out, option, value],
                    capsys, monkeypatch)
    assert code == 2
    line = error_line(err)
    assert what in line and len(line) < 500, line
    assert not out.exists()
    assert time.monotonic() - t < 30            # refused before drawing, not after


def test_table_numbers_checked():
    from flexslew.campaign import Campaign
    run = small().cases
    for key, v, what in [("samples", 10 ** 5000, "must be <="), ("seed", 2 ** 64, "must be <="),
                         ("samples", 2.0, "not a float"), ("chunk_size", True, "integer")]:
        with pytest.raises(CampaignError, match=what) as e:
            Campaign.from_table(run, {key: v})
        assert len(str(e.value)) < 300 and key in str(e.value)


def test_draw_progress_is_reported_from_the_start():
    # truth: the draw checks report every block as they go (the progress bar's feed)
    seen = []
    small(n=10).validate(block=3, progress=seen.append, keep=False)
    assert seen == [3, 3, 3, 1]


# --- exact thresholds, error rows ---------------------------------------------------------------

def test_requirement_thresholds_are_exact(ref):
    # truth: the rows' own metric values. A threshold at one row's exact value passes that
    # row, the next float below fails it; 6-digit rounding (0.1.0) could not tell them apart.
    from flexslew.campaign import Campaign, Requirement, run_chunk
    t = pq.read_table(ref[0] / "results.parquet")
    pe = t.column("peak_energy").to_numpy()
    v = float(np.sort(pe)[3])
    for thr, n_pass in ((v, int(np.sum(pe <= v))),
                        (float(np.nextafter(v, -np.inf)), int(np.sum(pe < v)))):
        r = Requirement.parse(f"peak_energy <= {thr!r}")
        assert r.threshold == thr and Requirement.parse(str(r)) == r
        camp = Campaign(cases=small().cases, dispersion=small().dispersion, requirements=(r,),
                        seed=4, samples=8, chunk_size=2)
        values, seeds = camp.draws(np.arange(8))
        cols = run_chunk(camp.cases, camp.dispersion.names, values, seeds, np.arange(8),
                         [str(x) for x in camp.requirements])
        assert cols["peak_energy"].tolist() == pe.tolist()
        assert int(np.sum(cols["passed"])) == n_pass


def _wild_scenario(tmp_path, torque):
    from flexslew.scenario import shipped_text
    text = shipped_text("pid-awc").replace("torque_limit_Nm = 0.5",
                                           f"torque_limit_Nm = {torque}")
    text = text.replace('type = "pid"', 'type = "pid"\nkp = 1e9\nkd = 1e9')
    f = tmp_path / "wild.toml"
    f.write_text(text)
    return f


def test_all_error_campaign_exits_nonzero(tmp_path, capsys, monkeypatch):
    f = _wild_scenario(tmp_path, "1e300")
    code, err = cli(["campaign", f, "--samples", "3", "--duration", "1", "--out",
                     tmp_path / "w", "--json"], capsys, monkeypatch)
    assert code == 2
    line = error_line(err)
    assert "every run" in line and "diverged" in line, line
    assert (tmp_path / "w" / "results.parquet").is_file()      # the rows are kept


def test_partial_errors_are_reported_and_exit_zero(tmp_path, capsys, monkeypatch):
    # the same diverging controller, but half the draws keep the 0.5 N m wheel (which holds it)
    f = _wild_scenario(tmp_path, "0.5")
    f.write_text(f.read_text() + '\n[campaign]\n[campaign.dispersions]\n'
                 'torque_limit_Nm = {dist = "choice", values = [0.5, 1e300]}\n')
    code, err = cli(["campaign", f, "--samples", "8", "--duration", "1", "--seed", "1",
                     "--out", tmp_path / "w", "--json"], capsys, monkeypatch)
    t = pq.read_table(tmp_path / "w" / "results.parquet").to_pylist()
    n_err = sum(r["error"] is not None for r in t)
    assert 0 < n_err < len(t)                 # both kinds of rows (seed 1 draws both)
    assert code == 0 and f"warning: {n_err} of {len(t)} runs" in err, err


def test_edited_results_parquet_is_not_trusted(ref, tmp_path):
    # replay compares with a row only from a results.parquet whose checksum holds; --resume
    # rebuilds it from the verified chunks
    out = tmp_path / "c"
    shutil.copytree(ref[0], out)
    _edit_float(out / "results.parquet")
    with pytest.raises(CampaignError, match="results.parquet: its rows do not match"):
        read_results(out)
    assert replay(out, 1, figure=False)["identical"] is None
    run_campaign(small(), out, resume=True, workers=1, report=False)
    assert_same(out, ref[1])
    assert replay(out, 1, figure=False)["identical"] is True
