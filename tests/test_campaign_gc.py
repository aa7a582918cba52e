"""The campaign and the garbage collector (issue 13): what ``run_campaign`` and the
``flexslew campaign`` command do to ``gc`` state, and that they leave the rows alone."""

import atexit
import gc
import os
import subprocess
import sys

import pytest

from flexslew.campaign import Campaign, read_results, run_campaign
from flexslew.campaign.runner import _start_up_objects_frozen
from flexslew.scenario import RunSpec
from flexslew import FlexibleSpacecraft, PIDAntiWindup

from campaign_bits import as_bits  # noqa: E402  (tests/campaign_bits.py)

CASES = (("pid", RunSpec(controller=PIDAntiWindup(), plant=FlexibleSpacecraft.paper(),
                         duration=1.0)),)
TABLE = {"dispersions": {"stiffness_scale.1": {"dist": "uniform", "low": 0.6, "high": 1.4}},
         "requirements": ["final_error_deg <= 50"]}


def _campaign():
    return Campaign.from_table(CASES, TABLE, samples=4, chunk_size=2, seed=3)


def test_run_freezes_start_up_objects_and_gives_them_back(tmp_path):
    # the truth: gc.get_freeze_count() counts the objects in the permanent generation; the
    # run phase sees a non-zero count (frozen), and the process is back to 0 afterwards
    if gc.get_freeze_count():
        pytest.skip("something in this test process froze objects before")
    seen = []
    run_campaign(_campaign(), tmp_path / "a", workers=1, report=False,
                 on_chunk=lambda k, n: seen.append(gc.get_freeze_count()))
    assert len(seen) == 2 and min(seen) > 0
    assert gc.get_freeze_count() == 0
    assert gc.isenabled()


def test_a_callers_freeze_is_left_to_the_caller(tmp_path):
    # a caller that froze objects itself: the runner neither freezes more (the permanent
    # generation would grow) nor unfreezes theirs (it would drop to 0)
    gc.freeze()
    try:
        mine = gc.get_freeze_count()
        seen = []
        run_campaign(_campaign(), tmp_path / "b", workers=1, report=False,
                     on_chunk=lambda k, n: seen.append(gc.get_freeze_count()))
        # (the count only falls, as frozen objects are freed by reference counting)
        assert len(seen) == 2 and 0 < seen[-1] <= seen[0] <= mine
        assert 0 < gc.get_freeze_count() <= seen[-1]
    finally:
        gc.unfreeze()


def test_collector_off_is_left_off(tmp_path):
    gc.disable()
    try:
        seen = []
        run_campaign(_campaign(), tmp_path / "c", workers=1, report=False,
                     on_chunk=lambda k, n: seen.append(gc.get_freeze_count()))
        assert seen == [0, 0] and not gc.isenabled()
    finally:
        gc.enable()


def test_freeze_is_undone_when_the_run_fails():
    # an exception inside the body still unfreezes (the context manager's __exit__)
    if gc.get_freeze_count():
        pytest.skip("something in this test process froze objects before")
    with pytest.raises(RuntimeError):
        with _start_up_objects_frozen():
            assert gc.get_freeze_count() > 0
            raise RuntimeError("boom")
    assert gc.get_freeze_count() == 0


def test_rows_do_not_depend_on_the_collector(tmp_path):
    # the same campaign with the collector as the runner leaves it and with it off for the
    # whole run: the rows are the same bits (the collector frees memory, it computes nothing)
    run_campaign(_campaign(), tmp_path / "on", workers=2, report=False)
    gc.disable()
    try:
        run_campaign(_campaign(), tmp_path / "off", workers=2, report=False)
    finally:
        gc.enable()
    assert as_bits(read_results(tmp_path / "on")) == as_bits(read_results(tmp_path / "off"))


def test_cli_registers_its_exit_freeze_once(tmp_path):
    # in a fresh process: two campaign commands register gc.freeze with atexit once between
    # them (it runs before the interpreter's teardown), and the process exits cleanly with
    # its files complete
    code = f"""
import atexit, gc, json, sys
calls = []
real = atexit.register
def recording(fn, *a, **k):
    calls.append(fn)
    return real(fn, *a, **k)
atexit.register = recording
from typer.testing import CliRunner
from flexslew.cli import app
r = CliRunner()
for k in (1, 2):
    res = r.invoke(app, ["campaign", "pid-awc-is", "--samples", "2", "--duration", "1",
                         "--out", r"{tmp_path}/c%d" % k, "--json"])
    assert res.exit_code == 0, res.output
    json.loads(res.stdout)
print("freeze-registrations", sum(fn is gc.freeze for fn in calls))
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300, env={**os.environ})
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.split()[-2:] == ["freeze-registrations", "1"]
    for k in (1, 2):
        assert (tmp_path / f"c{k}" / "summary.html").stat().st_size > 0
        assert read_results(tmp_path / f"c{k}").num_rows == 2


def test_every_command_freezes_at_exit(tmp_path):
    # in a fresh process: the console entry point (flexslew.cli.main) registers gc.freeze
    # with atexit once for any command (here --version twice); an exit handler registered
    # before it runs after it, and sees the frozen objects (the teardown then skips them)
    code = """
import atexit, gc, sys
atexit.register(lambda: print("frozen-at-exit", gc.get_freeze_count() > 0))
calls = []
real = atexit.register
def recording(fn, *a, **k):
    calls.append(fn)
    return real(fn, *a, **k)
atexit.register = recording
from flexslew.cli import main
for _ in range(2):
    sys.argv = ["flexslew", "--version"]
    try:
        main()
    except SystemExit:
        pass
print("freeze-registrations", sum(fn is gc.freeze for fn in calls))
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120, env={**os.environ})
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.split()[-4:] == ["freeze-registrations", "1", "frozen-at-exit", "True"]
