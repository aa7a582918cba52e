"""Bad input at the edges gives a clear error (FlexslewError), never a traceback."""

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from flexslew import ReferenceModel, SimulationError
from flexslew.cli import app
from flexslew.engine import MAX_STEPS, steps_for

runner = CliRunner()


def _error_text(res):
    return f"{res.output}{getattr(res, 'stderr', '')}{res.exception!r}"


def test_simulate_out_is_a_file(tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    res = runner.invoke(app, ["simulate", "pid-awc", "--out", str(f)])
    assert res.exit_code != 0
    assert "exists and is not a directory" in _error_text(res)


def test_shaper_vtol_out_of_range():
    res = runner.invoke(app, ["shaper", "zvdd:3.161:0.004", "--vtol", "2"])
    assert res.exit_code != 0
    assert "0 < vtol < 1" in _error_text(res)


def test_shaper_plot_into_new_directory(tmp_path):
    path = tmp_path / "new" / "dir" / "s.png"
    res = runner.invoke(app, ["shaper", "zvdd:3.161:0.004", "--plot", str(path), "--json"])
    assert res.exit_code == 0, res.output
    assert path.stat().st_size > 0


def test_zero_target_refused():
    with pytest.raises(SimulationError, match="target = 0"):
        ReferenceModel(target=0.0)
    # found by a red-team pass: a 1e-300 rad slew ran and reported a 7.7e300 % overshoot
    with pytest.raises(SimulationError, match=r"target = -1e-300 rad: below 1e-09 rad"):
        ReferenceModel(target=-1e-300)
    assert ReferenceModel(target=1e-9).target == 1e-9


def test_too_many_steps_refused():
    # memory, not a NumPy allocation error
    with pytest.raises(SimulationError, match="more than"):
        steps_for((MAX_STEPS + 1) * 1e-3, 1e-3)
    assert steps_for(60.0, 1e-3) == 60000


# --------------------------------------------------------------------------------------------
# Output paths (issue 9): one line "error: ..." and exit 2; nothing written outside --out
# --------------------------------------------------------------------------------------------
SHORT = '[controller]\ntype = "vsofc"\nswitching = "tanh"\n'


def _short(tmp_path):
    p = tmp_path / "short.toml"
    p.write_text('duration_s = 2.0\n' + SHORT)
    return p


def _one_error_line(res, *words):
    # truth: docs/develop.md, "The CLI prints `error: <message>` and exits with status 2"
    assert res.exit_code == 2, res.output
    # pre-run warnings (flexslew.tuning.check, "warning: ..." lines) may precede the error
    lines = [ln for ln in res.output.splitlines() if not ln.startswith("warning: ")]
    assert lines and lines[0].startswith("error: ") and "Traceback" not in res.output, res.output
    for w in words:
        assert w in res.output, res.output


def test_planted_symlinks_in_out_are_not_followed(tmp_path):
    # truth: OutputDir replaces a link found inside the directory, never writes through it;
    # the victim's content is a sentinel that must survive
    victim = tmp_path / "victim"
    victim.write_text("sentinel")
    out = tmp_path / "out"
    out.mkdir()
    for name in ("metrics.json", "timeseries.csv", "scenario.toml", "figure.png"):
        (out / name).symlink_to(victim)
    res = runner.invoke(app, ["simulate", str(_short(tmp_path)), "--out", str(out), "--plot",
                              "--json"])
    assert res.exit_code == 0, res.output
    assert victim.read_text() == "sentinel"
    assert not (out / "metrics.json").is_symlink()
    assert json.loads((out / "metrics.json").read_text()) == json.loads(res.stdout)


def test_reproduce_out_symlink_and_file(tmp_path, monkeypatch):
    # reproduce writes through OutputDir too: a planted DIR/metrics.json -> victim is replaced
    import flexslew.report as report
    victim = tmp_path / "victim"
    victim.write_text("sentinel")
    out = tmp_path / "rep"
    out.mkdir()
    (out / "metrics.json").symlink_to(victim)
    (out / "scenarios").mkdir()
    (out / "scenarios" / "vsofc.toml").symlink_to(victim)
    rep = report.reproduce(out, names=("vsofc",), changes={"duration_s": 2.0}, workers=1)
    assert victim.read_text() == "sentinel"
    assert set(json.loads((out / "metrics.json").read_text())) == set(rep.metrics)
    # --out that is an existing FILE: an error before any run (was a FileExistsError)
    f = tmp_path / "afile"
    f.write_text("x")
    monkeypatch.setattr(report, "run_cases", lambda *a, **k: pytest.fail("ran before the check"))
    res = runner.invoke(app, ["reproduce", "--out", str(f)])
    _one_error_line(res, str(f), "not a directory")
    assert f.read_text() == "x"


@pytest.mark.parametrize("where", ["under-file", "proc", "proc-file", "dir-is-file"])
def test_simulate_out_unwritable(tmp_path, where):
    f = tmp_path / "afile"
    f.write_text("x")
    out = {"under-file": f / "sub", "proc": Path("/proc/flexslew-out"),
           "proc-file": Path("/proc/version"), "dir-is-file": f}[where]
    res = runner.invoke(app, ["simulate", str(_short(tmp_path)), "--out", str(out)])
    _one_error_line(res, "--out", str(out))


def test_simulate_out_read_only(tmp_path, monkeypatch):
    # root ignores permission bits: the read-only file system is simulated at os.open
    import errno
    import os

    real_open = os.open

    def ro_open(path, flags, *a, **k):
        if flags & os.O_WRONLY or flags & os.O_CREAT:
            raise OSError(errno.EROFS, "Read-only file system", path)
        return real_open(path, flags, *a, **k)

    monkeypatch.setattr(os, "open", ro_open)
    res = runner.invoke(app, ["simulate", str(_short(tmp_path)), "--out", str(tmp_path / "o")])
    _one_error_line(res, "Read-only file system", "not writable")


def test_simulate_disk_full(tmp_path, monkeypatch):
    # truth: ENOSPC from os.write is an OutputError ("the disk is full"), the partial
    # temporary file is removed, no half-written metrics.json is left
    import errno
    import os

    def full(fd, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    out = tmp_path / "o"
    monkeypatch.setattr(os, "write", full)
    res = runner.invoke(app, ["simulate", str(_short(tmp_path)), "--out", str(out)])
    _one_error_line(res, "disk is full")
    assert [p.name for p in out.iterdir()] == []


@pytest.mark.parametrize("name,words", [("x.toml", ["unknown image format 'toml'"]),
                                         ("noext", ["no image format suffix"]),
                                         ("afile/x.png", ["not a directory"]),
                                         ("adir", ["is a directory"]),
                                         ("/proc/x.png", ["/proc"])])
def test_shaper_plot_bad_path(tmp_path, name, words):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir").mkdir()
    path = name if name.startswith("/") else str(tmp_path / name)
    res = runner.invoke(app, ["shaper", "zvdd:3.161:0.004", "--plot", path])
    _one_error_line(res, "--plot", *words)
    assert not (tmp_path / "x.toml").exists()


def test_shaper_plot_replaces_a_planted_link(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("sentinel")
    (tmp_path / "s.png").symlink_to(victim)
    res = runner.invoke(app, ["shaper", "zvdd:3.161:0.004", "--plot", str(tmp_path / "s.png"),
                              "--json"])
    assert res.exit_code == 0, res.output
    assert victim.read_text() == "sentinel"
    assert (tmp_path / "s.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_unexpected_exception_is_one_line_exit_1(monkeypatch):
    # the documented last-resort guard (cli/__init__.py): a bug prints one line and exits 1;
    # FLEXSLEW_TRACEBACK=1 lets the traceback through
    import flexslew.scenario as scenario

    def boom(*a, **k):
        raise KeyError("bug")

    monkeypatch.setattr(scenario, "list_scenarios", boom)
    res = runner.invoke(app, ["scenarios"])
    assert res.exit_code == 1
    assert res.output.startswith("error: internal error (KeyError") and "report" in res.output
    assert "Traceback" not in res.output
    monkeypatch.setenv("FLEXSLEW_TRACEBACK", "1")
    res = runner.invoke(app, ["scenarios"])
    assert isinstance(res.exception, KeyError)


@pytest.mark.parametrize("args", [["report", "skew60-pid-awc"], ["analyse", "skew60-pid-awc-zvd"]])
def test_single_axis_commands_say_a_three_axis_name_is_one(args, tmp_path):
    # found by a red-team pass: "no such shipped scenario ... did you mean 'pid-awc'?" for a
    # name that `flexslew scenarios` lists
    if args[0] == "report":
        args = args + ["--out", str(tmp_path / "r")]
    res = runner.invoke(app, args)
    assert res.exit_code == 2
    text = _error_text(res)
    assert "a shipped three-axis scenario; this takes single-axis scenarios" in text
    assert "no such shipped scenario" not in text


def test_bracketed_words_and_units_are_shown():
    # found by a red-team pass: Rich read "[plant]", "[s]", "[rad/s]" as style tags and
    # dropped them from the help and from the tables' column headers
    res = runner.invoke(app, ["simulate", "--help"])
    assert "[command] or [metrics] table" in " ".join(res.output.split())
    res = runner.invoke(app, ["shaper", "zv:3:0.01"])
    assert res.exit_code == 0 and "t [s]" in res.output and "V [%]" in res.output
    res = runner.invoke(app, ["model"])
    assert res.exit_code == 0 and "[rad/s]" in res.output


def test_a_three_axis_file_given_to_a_single_axis_loader_is_named_as_one(tmp_path):
    # found by a review: a three-axis file gave about eight "unknown key" lines
    from flexslew import ScenarioError
    from flexslew.scenario import load_scenario
    p = tmp_path / "s3.toml"
    p.write_text('kind = "three-axis"\n[plant]\nJ = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], '
                 '[0.0, 0.0, 1.0]]\n', encoding="utf-8")
    with pytest.raises(ScenarioError, match=r'a three-axis scenario \(kind = "three-axis"\); '
                                            r'this takes single-axis scenarios'):
        load_scenario(p)
    res = runner.invoke(app, ["analyse", str(p)])
    assert res.exit_code == 2 and "unknown" not in _error_text(res)
