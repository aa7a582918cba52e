"""Campaigns on real Dask clusters: a `dask scheduler` + two `dask worker` processes on
127.0.0.1 (random free ports), and a LocalCluster. The rows must equal the in-process run bit
for bit; a worker killed mid-campaign must not lose or duplicate a sample."""

import os
import signal
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner
from campaign_bits import as_bits  # noqa: E402  (tests/campaign_bits.py)

pytestmark = pytest.mark.cluster

N = 40
ARGS = ["vsofc-sc-is", "--samples", str(N), "--seed", "21", "--duration", "3",
        "--chunk-size", "5", "--json"]




def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def dask_cluster(n_workers=2):
    """`dask scheduler` and `n_workers` `dask worker --no-nanny` processes (each pid is the
    worker itself, so killing it kills exactly that worker); all killed on exit."""
    from distributed import Client

    dask = str(Path(sys.executable).with_name("dask"))
    port = free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    procs = []
    try:
        procs.append(subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port",
                                       str(port), "--no-dashboard"], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        for _ in range(n_workers):
            procs.append(subprocess.Popen([dask, "worker", addr, "--host", "127.0.0.1",
                                           "--nthreads", "1", "--no-nanny", "--no-dashboard",
                                           "--death-timeout", "60"], env=env,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        with Client(addr, timeout="30s") as c:
            c.wait_for_workers(n_workers, timeout=90)
        yield addr, procs[1:]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
        for p in procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                pass


def cli(args):
    from flexslew.cli import app
    r = CliRunner().invoke(app, ["campaign", *args])
    assert r.exit_code == 0, r.output
    return r


@pytest.fixture(scope="module")
def local_rows(tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "c"
    cli([*ARGS, "--out", str(out)])
    return as_bits(pq.read_table(out / "results.parquet"))


def test_scheduler_rows_equal_local_rows(local_rows, tmp_path):
    with dask_cluster(2) as (addr, _):
        cli([*ARGS, "--out", str(tmp_path / "d"), "--scheduler", addr])
    assert as_bits(pq.read_table(tmp_path / "d" / "results.parquet")) == local_rows


def test_killed_worker_campaign_completes(local_rows, tmp_path):
    # truth: the in-process run of the same campaign; every sample present exactly once
    from flexslew.campaign import Campaign, load_cases, run_campaign
    from dataclasses import replace

    cases, table = load_cases(["vsofc-sc-is"])
    cases = tuple((n, replace(r, duration=3.0)) for n, r in cases)
    camp = Campaign.from_table(cases, table, samples=N, seed=21, chunk_size=2)
    killed = []
    with dask_cluster(2) as (addr, workers):
        def kill_one(k, done):
            if not killed:
                os.kill(workers[0].pid, signal.SIGKILL)
                killed.append((k, done))
        res = run_campaign(camp, tmp_path / "k", scheduler=addr, on_chunk=kill_one)
        assert workers[0].wait(timeout=10) == -signal.SIGKILL
    assert killed and killed[0][1] < N          # killed while chunks were outstanding
    assert res.chunks_run == 20
    t = pq.read_table(tmp_path / "k" / "results.parquet")
    assert sorted(t.column("sample").to_pylist()) == list(range(N))
    assert as_bits(t) == local_rows


def test_local_cluster_rows_equal_local_rows(local_rows, tmp_path):
    cli([*ARGS, "--out", str(tmp_path / "lc"), "--scheduler", "local", "--workers", "2"])
    assert as_bits(pq.read_table(tmp_path / "lc" / "results.parquet")) == local_rows


def test_unreachable_scheduler_is_a_clear_error(tmp_path):
    from flexslew import CampaignError
    from flexslew.campaign import Campaign, load_cases, run_campaign

    cases, table = load_cases(["vsofc-sc-is"])
    camp = Campaign.from_table(cases, table, samples=2)
    t0 = time.perf_counter()
    with pytest.raises(CampaignError, match="cannot connect"):
        run_campaign(camp, tmp_path / "u", scheduler=f"tcp://127.0.0.1:{free_port()}")
    assert time.perf_counter() - t0 < 60
