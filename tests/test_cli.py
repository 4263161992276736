"""Command-line plumbing: the exit statuses, a mistake as one line, and the progress line."""

import contextlib
import errno
import io
import math
import os
import subprocess

import pytest
from conftest import NO_PLOT, ROOT, SMALL, snapshot
from conftest import cli as run_module

from vsr_mj.config import ConfigError
from vsr_mj.runs import cli
from vsr_mj.system import records
from vsr_mj.system.records import RecordError


def test_the_exit_statuses_are_the_readmes():
    assert (cli.EXIT_FAILED, cli.EXIT_CONFIG, cli.EXIT_DIVERGED, cli.EXIT_INTERRUPTED) == (1, 2, 3, 130)


@pytest.mark.parametrize("error", [ConfigError("seed: must be >= 0, got -1"), RecordError("/x/best.json: no such file")])
def test_a_mistake_is_one_line_and_exit_2(error, capsys):
    with pytest.raises(SystemExit) as e, cli.user_errors("vsr_mj.render"):
        raise error
    assert e.value.code == 2
    assert capsys.readouterr().err == f"vsr_mj.render: error: {error}\n"


def test_a_bug_keeps_its_traceback():
    with pytest.raises(KeyError), cli.user_errors("vsr_mj.main"):
        raise KeyError("bug")


@pytest.mark.parametrize("s, text", [(0.4, "0m00s"), (59.6, "1m00s"), (125, "2m05s"), (3725, "1h02m"), (math.inf, "?"), (math.nan, "?")])
def test_durations_read_as_minutes_or_hours(s, text):
    assert cli.duration(s) == text


def test_progress_off_a_terminal_prints_every_twentieth_generation_and_the_last(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr("sys.stderr", err)
    p = cli.Progress(40, quiet=False, label="worm-even-sensing seed 0")
    for gen in range(1, 41):
        p.update(gen, best=12.345, evals_per_s=100.0, left_s=61.0)
    lines = err.getvalue().splitlines()
    assert len(lines) == 20 and lines[0].startswith("worm-even-sensing seed 0 [#")
    assert lines[-1] == f"worm-even-sensing seed 0 [{'#' * 24}] gen 40/40  best 12.3 mm  100.0 evals/s  left 1m01s"
    err.truncate(0)
    quiet = cli.Progress(40, quiet=True, label="x")
    quiet.update(40, 1.0, 1.0, 1.0)
    assert err.getvalue() == ""


def test_progress_off_a_terminal_is_never_silent_for_more_than_a_minute(monkeypatch):
    err, clock = io.StringIO(), [0.0]
    monkeypatch.setattr("sys.stderr", err)
    monkeypatch.setattr(cli.time, "monotonic", lambda: clock[0])
    p = cli.Progress(10**6, quiet=False, label="x")  # a twentieth: 50,000 generations
    for gen in range(1, 301):
        clock[0] += 1.0  # a generation a second
        p.update(gen, best=1.0, evals_per_s=1.0, left_s=1.0)
    assert [line.split("gen ")[1].split("/")[0] for line in err.getvalue().splitlines()] == ["60", "120", "180", "240", "300"]


# ---------------------------------------------------------------------------- operating-system errors
@pytest.mark.parametrize(
    "error, hint",
    [
        (OSError(errno.ENOSPC, "No space left on device", "/r/checkpoint.json"), "the disk is full"),
        (PermissionError(errno.EACCES, "Permission denied", "/r"), "vsr_mj cannot write there"),
        (OSError(errno.ENAMETOOLONG, "File name too long", "/r/xxx"), "a name too long"),
    ],
)
def test_an_os_error_is_one_line_naming_the_path_and_what_to_do(error, hint, capsys):
    with pytest.raises(SystemExit) as e, cli.user_errors("vsr_mj.main"):
        raise error
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.count("\n") == 1 and err.startswith(f"vsr_mj.main: error: {error.filename}: ") and hint in err


def test_ctrl_c_is_one_line_and_exit_130(capsys):
    with pytest.raises(SystemExit) as e, cli.user_errors("vsr_mj.main", "interrupted; resume=true continues"):
        raise KeyboardInterrupt
    assert e.value.code == 130 and capsys.readouterr().err == "vsr_mj.main: interrupted; resume=true continues\n"


@pytest.mark.robustness
@pytest.mark.parametrize("where", ["a file", "a long name"])
def test_a_run_folder_that_cannot_be_made_is_one_line_and_exit_2(tmp_path, where):
    run = tmp_path / "file" if where == "a file" else tmp_path / ("x" * 300)
    if where == "a file":
        run.write_text("mine\n")
    res = run_module("vsr_mj.main", *SMALL, f"hydra.run.dir={run}")
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert ("a file is in the way" if where == "a file" else "a name too long") in res.stderr
    assert where != "a file" or run.read_text() == "mine\n"


@contextlib.contextmanager
def tmpfs(folder, options: str):
    """A 1 MiB tmpfs mounted at `folder` with `options` (the test skipped, saying why, where this machine cannot mount one)."""
    folder.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size=1m{options}", "tmpfs", str(folder)], capture_output=True, text=True)
    if r.returncode:
        pytest.skip(f"cannot mount a tmpfs here ({r.stderr.strip() or 'mount failed'})")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], capture_output=True)


@pytest.fixture
def small_disk(tmp_path):
    """A 1 MiB tmpfs at tmp_path/disk."""
    with tmpfs(tmp_path / "disk", "") as d:
        yield d


def _fill(disk, leave_bytes):
    free = os.statvfs(disk).f_bavail * os.statvfs(disk).f_frsize
    (disk / "filler").write_bytes(b"\0" * max(0, free - leave_bytes))


def _history(run):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in records.read_history(run / records.HISTORY)]


@pytest.mark.robustness
def test_a_full_disk_ends_a_run_with_one_line_and_resume_finishes_it_as_if_nothing_happened(small_disk, tmp_path):
    over = [*SMALL, "ea.n_gen=6", "record_trajectories=true"]
    whole = tmp_path / "whole"
    assert run_module("vsr_mj.main", *over, f"hydra.run.dir={whole}").returncode == 0
    run = small_disk / "run"
    _fill(small_disk, 48 * 1024)  # room for the first records, not for them all
    res = run_module("vsr_mj.main", *over, f"hydra.run.dir={run}")
    assert res.returncode == 2, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "the disk is full" in res.stderr and "resume=true" in res.stderr
    assert not list(run.glob(".*.tmp")) and not (run / records.RESULT).exists()  # nothing half-written
    for p in run.glob("*.json"):
        records.read_json(p)  # every record there is whole
    (small_disk / "filler").unlink()
    assert run_module("vsr_mj.main", *over, "resume=true", f"hydra.run.dir={run}").returncode == 0
    assert _history(run) == _history(whole)
    assert records.read_json(run / records.BEST) == records.read_json(whole / records.BEST)


@pytest.mark.robustness
def test_a_report_on_a_full_disk_leaves_its_folder_as_it_was(small_disk, tmp_path, finished_run):
    sweep = tmp_path / "sweep"
    (sweep / "a").mkdir(parents=True)
    for p in finished_run.iterdir():
        if p.is_file():
            (sweep / "a" / p.name).write_bytes(p.read_bytes())
    out = small_disk / "rep"
    out.mkdir()
    (out / "report.md").write_text("the last report\n")
    before = snapshot(out)
    _fill(small_disk, 16 * 1024)
    res = run_module("vsr_mj.report", str(sweep), "--out", str(out))
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and "the disk is full" in res.stderr, res.stderr
    assert snapshot(out) == before and sorted(p.name for p in small_disk.iterdir()) == ["filler", "rep"]


@pytest.mark.parametrize("form", ["--config-dir", "--config-dir="])
def test_a_users_config_file_with_a_yaml_error_is_one_line_naming_it(tmp_path, form):
    (tmp_path / "morph").mkdir()
    bad = tmp_path / "morph" / "ell.yaml"
    bad.write_text('name: ell\nlayers:\n  - ["#..",\n     "###"\n')
    where = [f"--config-dir={tmp_path}"] if form.endswith("=") else ["--config-dir", str(tmp_path)]
    res = run_module("vsr_mj.main", *where, "morph=ell", *SMALL, f"hydra.run.dir={tmp_path / 'run'}")
    assert res.returncode == 1 and res.stderr.strip().splitlines() == [res.stderr.strip()], res.stderr
    assert res.stderr.startswith(f"vsr_mj.main: error: {bad}: not valid YAML (line 5, column 1)")
    assert not (tmp_path / "run").exists()


@pytest.mark.robustness
def test_a_read_only_file_system_is_one_line_for_a_run_and_a_report(tmp_path, finished_run):
    with tmpfs(tmp_path / "ro", ",ro") as ro:
        res = run_module("vsr_mj.main", *SMALL, f"hydra.run.dir={ro / 'run'}")
        assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and "read-only" in res.stderr, res.stderr
        res = run_module("vsr_mj.report", str(finished_run.parent), "--out", str(ro / "rep"), "--no-cards")  # the shared run untouched
        assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1 and "read-only" in res.stderr, res.stderr
        assert list(ro.iterdir()) == []


@pytest.mark.slow
@pytest.mark.robustness
def test_ctrl_c_stops_a_run_with_one_line_and_resume_finishes_it(tmp_path):
    import signal

    from conftest import start_main, wait_for_generation

    run = tmp_path / "run"
    over = ["experiment=smoke", "ea.n_gen=80", "sim.n_sim=400", NO_PLOT]
    proc = start_main(*over, f"hydra.run.dir={run}")
    wait_for_generation(run, proc, 2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and err.strip().splitlines()[-1].startswith("vsr_mj.main: interrupted (Ctrl-C)"), err
    assert "Traceback" not in err and not (run / records.RESULT).exists()
    assert run_module("vsr_mj.main", *over, "resume=true", f"hydra.run.dir={run}").returncode == 0


def test_ctrl_c_wrapped_by_a_compiled_call_is_still_one_line(capsys):
    with pytest.raises(SystemExit) as e, cli.user_errors("vsr_mj.main"):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as k:
            raise SystemError("CPUDispatcher(<function floor_after>) returned a result with an exception set") from k
    assert e.value.code == 130 and capsys.readouterr().err == "vsr_mj.main: interrupted (Ctrl-C)\n"


def test_a_full_disk_tells_a_run_to_resume_and_other_commands_to_run_again(capsys):
    full = OSError(errno.ENOSPC, "No space left on device", "/r/video.mp4")
    for prog, advice in (
        ("vsr_mj.main", "resume=true"),
        ("vsr_mj.render", "run the same command again"),
        ("vsr_mj.report", "run the same command again"),
    ):
        with pytest.raises(SystemExit), cli.user_errors(prog):
            raise full
        err = capsys.readouterr().err
        assert advice in err and (prog == "vsr_mj.main") == ("resume=true" in err)


def test_a_log_line_the_disk_cannot_take_is_one_warning_not_a_traceback(tmp_path, capsys):
    import logging

    h = cli.RunLog(str(tmp_path / "main.log"), delay=True)
    h.stream = open("/dev/full", "w")  # every write fails with ENOSPC
    log = logging.getLogger("vsr_mj.test_full")
    log.addHandler(h)
    try:
        for _ in range(3):
            log.warning("a line")
    finally:
        log.removeHandler(h)
        h.stream = None
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "main.log: No space left on device; the disk is full" in err and "Traceback" not in err


COMMAND_LINES = [  # a command line, and the compositions it saves (Hydra's count less ours)
    (["experiment=smoke"], 1),  # no config sets hydra.mode: Hydra appends hydra.mode=RUN
    (["experiment=smoke", "hydra.mode=RUN", "seed=3"], 1),  # a processes job's command line
    (["morph=biped", "controller=nonsensing", "ea.n_gen=1", "physics.static_friction=0.5"], 1),
    (["--config-dir", str(ROOT / "tests" / "conf"), "controller=constant"], 1),
    (["+foo=1"], 1),  # composes; the run's callback refuses it (exit 2)
    (["hydra.mode=MULTIRUN", "seed=5", "hydra/launcher=basic"], 2),  # a mode from the composition: a sweep of one job
    (["-m", "seed=0,1,2", "hydra/launcher=basic"], 3),  # checked, then launched: each job once (4 saved), less the run's try
    (["morph=nope"], -1),  # composition errors, word for word, after the run's try
    (["ea.n_gen=abc"], -1),
]


@pytest.mark.parametrize(
    "line, saved", COMMAND_LINES, ids=lambda x: " ".join("tests/conf" if "/" in a else a for a in x) if isinstance(x, list) else None
)
def test_a_command_line_composes_each_config_once_into_the_config_hydra_composes(line, saved, tmp_path, monkeypatch):
    import hydra_probe
    from hydra._internal.config_loader_impl import ConfigLoaderImpl

    composing = ConfigLoaderImpl.load_configuration
    compositions = []
    monkeypatch.setattr(ConfigLoaderImpl, "load_configuration", lambda self, *a, **k: compositions.append(1) or composing(self, *a, **k))
    seen = {}
    for once in (False, True):
        monkeypatch.setattr(hydra_probe, "ONCE", once)
        hydra_probe.calls.clear()
        compositions.clear()
        res = run_module("hydra_probe", *line, f"hydra.run.dir={tmp_path / 'run'}", f"hydra.sweep.dir={tmp_path / 'sweep'}", cwd=tmp_path)
        seen[once] = (res.returncode, res.stderr, list(hydra_probe.calls), len(compositions))
    (code, err, calls, hydras), (code1, err1, calls1, ours) = seen[False], seen[True]
    assert (code1, err1) == (code, err)
    assert calls1 == calls  # the config and Hydra's node, as YAML, of every run and job
    assert len(calls) == (0 if code else 3 if "seed=0,1,2" in line else 1)
    assert hydras - ours == saved
