"""Command-line plumbing: the exit statuses, a mistake as one line, and the progress line."""

import io
import math

import pytest

from vsr_mj import cli
from vsr_mj.config import ConfigError
from vsr_mj.records import RecordError


def test_the_exit_statuses_are_the_readmes():
    assert (cli.EXIT_FAILED, cli.EXIT_CONFIG, cli.EXIT_DIVERGED) == (1, 2, 3)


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
