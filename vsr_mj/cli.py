"""Command-line plumbing: every exit status, one clear line for a mistake, and the progress line."""

from __future__ import annotations

import contextlib
import logging
import os
import sys

import numpy as np

from vsr_mj.config import ConfigError
from vsr_mj.records import RecordError

# The exit statuses of the four commands (README, "Exit status").
EXIT_FAILED = 1  # a sweep with a failed job, or a bug (with its traceback); Hydra's composition errors exit 1 too
EXIT_CONFIG = 2  # a config or input mistake
EXIT_DIVERGED = 3  # every evaluation of the run diverged: its records are complete but hold no result


class RunLog(logging.FileHandler):
    """The run's main.log (Hydra's job log), never written through a link.

    Opened with O_NOFOLLOW; while main.log is a link nothing is written to it (the error that
    refuses the folder, `records.FolderLock`, names the link on stderr).
    """

    def _open(self):
        fd = os.open(self.baseFilename, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0), 0o666)
        return os.fdopen(fd, "a", encoding=self.encoding, errors=self.errors)

    def emit(self, record: logging.LogRecord) -> None:
        if self.stream is None and os.path.islink(self.baseFilename):
            return
        super().emit(record)


class RunDiverged(RuntimeError):
    """Every evaluation of a run diverged: its records are complete but hold no result."""


@contextlib.contextmanager
def user_errors(prog: str):
    """Report a ConfigError or RecordError as `prog: error: ...` on stderr and exit with status 2.

    Anything else propagates with its traceback: it is a bug, not a mistake in the input.
    """
    try:
        yield
    except (ConfigError, RecordError) as e:
        print(f"{prog}: error: {e}", file=sys.stderr, flush=True)
        raise SystemExit(EXIT_CONFIG) from None


class Progress:
    """One status line per generation on stderr: generation, best, evaluations/s, time left."""

    def __init__(self, total: int, quiet: bool, label: str):
        self.total, self.quiet, self.label = total, quiet, label
        self.tty = sys.stderr.isatty()
        self.every = 1 if self.tty else max(1, total // 20)

    def update(self, gen: int, best: float, evals_per_s: float, left_s: float) -> None:
        """Show generation `gen` of the total: the best fitness (mm), the rate and the time left (s)."""
        if self.quiet or not (self.tty or gen % self.every == 0 or gen == self.total):
            return
        width = 24
        done = int(width * gen / max(self.total, 1))
        bar = "#" * done + "." * (width - done)
        line = f"{self.label} [{bar}] gen {gen}/{self.total}  best {best:.1f} mm  {evals_per_s:.1f} evals/s  left {duration(left_s)}"
        end = "\r" if self.tty and gen < self.total else "\n"
        print(line, end=end, file=sys.stderr, flush=True)


def duration(s: float) -> str:
    """`s` seconds as `1h02m` or `3m07s` ("?" if not finite)."""
    if not np.isfinite(s):
        return "?"
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}h{m:02d}m" if h else f"{m}m{sec:02d}s"
