"""Command-line plumbing: every exit status, one clear line for a mistake, and the progress line."""

from __future__ import annotations

import contextlib
import copy
import errno
import logging
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, cast

import numpy as np
from hydra.experimental.callback import Callback

from vsr_mj.config import ConfigError
from vsr_mj.system.records import RecordError

# The exit statuses of the four commands (README, "Exit status").
EXIT_FAILED = (
    1  # a sweep with a failed job (2 if all were config mistakes), or a bug (with its traceback); Hydra's composition errors exit 1 too
)
EXIT_CONFIG = 2  # a config or input mistake
EXIT_DIVERGED = 3  # every evaluation of the run diverged: its records are complete but hold no result
EXIT_INTERRUPTED = 130  # Ctrl-C (128 + SIGINT): the last complete generation is in checkpoint.json

_FULL = "the disk is full (or the quota is used up): free some space, then {again}"
RESUME = "run the same command with resume=true"  # what a run or sweep does after a full disk
AGAIN = "run the same command again"  # render, report, export: they have no resume
_DENIED = "vsr_mj cannot write there: choose another folder (hydra.run.dir, hydra.sweep.dir, --out) or change its permissions"
OS_HINTS: dict[int | None, str] = {  # what to do about an operating-system error, by errno (None: none)
    errno.ENOSPC: _FULL,
    errno.EDQUOT: _FULL,
    errno.EACCES: _DENIED,
    errno.EPERM: _DENIED + " (an immutable file or folder refuses even its owner)",
    errno.EROFS: "the file system is read-only: choose another folder",
    errno.ENAMETOOLONG: "a name too long for the file system: choose a shorter folder name",
    errno.ENOTDIR: "a part of the path is a file, not a folder: choose another folder",
    errno.EEXIST: "a file is in the way of a folder: choose another folder",
    errno.EISDIR: "a folder is in the way of a file: remove it or choose another folder",
}


def os_error(e: OSError, again: str = RESUME) -> str:
    """An operating-system error as one line: the path, what went wrong and what to do (`again`:
    how to continue after freeing space, `RESUME` for runs, `AGAIN` for the other commands)."""
    where = f"{e.filename}: " if e.filename else ""
    if e.filename2:
        where = f"{e.filename} -> {e.filename2}: "
    hint = OS_HINTS.get(e.errno)
    return f"{where}{e.strerror or e}" + (f"; {hint.format(again=again)}" if hint else "")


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

    def handleError(self, record: logging.LogRecord) -> None:
        """A line main.log cannot take (a full disk) is one line on stderr, once, not logging's traceback;
        the error itself reaches the run as an OSError at its next record, naming that file."""
        e = sys.exc_info()[1]
        if not isinstance(e, OSError):
            return super().handleError(record)
        if not getattr(self, "_told", False):
            self._told = True
            print(f"vsr_mj.main: warning: {self.baseFilename}: {os_error(e)}; its lines go to stderr only", file=sys.stderr, flush=True)


class RunDiverged(RuntimeError):
    """Every evaluation of a run diverged: its records are complete but hold no result."""


@contextlib.contextmanager
def user_errors(prog: str, interrupted: str = "interrupted (Ctrl-C)"):
    """Report a ConfigError, RecordError or operating-system error (`os_error`) as one line,
    `prog: error: ...`, on stderr and exit with status 2; Ctrl-C as one line, status 130.

    Anything else propagates with its traceback: it is a bug, not a mistake in the input.
    """
    try:
        yield
    except (ConfigError, RecordError) as e:
        print(f"{prog}: error: {e}", file=sys.stderr, flush=True)
        raise SystemExit(EXIT_CONFIG) from None
    except OSError as e:
        print(f"{prog}: error: {os_error(e, RESUME if prog == 'vsr_mj.main' else AGAIN)}", file=sys.stderr, flush=True)
        raise SystemExit(EXIT_CONFIG) from None
    except KeyboardInterrupt:
        print(f"{prog}: {interrupted}", file=sys.stderr, flush=True)
        raise SystemExit(EXIT_INTERRUPTED) from None
    except Exception as e:  # Ctrl-C inside a compiled call comes back wrapped (numba: SystemError)
        if not _caused_by_interrupt(e):
            raise
        print(f"{prog}: {interrupted}", file=sys.stderr, flush=True)
        raise SystemExit(EXIT_INTERRUPTED) from None


def _caused_by_interrupt(e: BaseException | None) -> bool:
    seen = set()
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False


class Progress:
    """One status line per generation on stderr: generation, best, evaluations/s, time left.

    Off a terminal (a log), a line every twentieth of the run, and at least one every `SILENCE_S`."""

    SILENCE_S = 60.0

    def __init__(self, total: int, quiet: bool, label: str):
        self.total, self.quiet, self.label = total, quiet, label
        self.tty = sys.stderr.isatty()
        self.every = 1 if self.tty else max(1, total // 20)
        self.shown = time.monotonic()

    def update(self, gen: int, best: float, evals_per_s: float, left_s: float) -> None:
        """Show generation `gen` of the total: the best fitness (mm), the rate and the time left (s)."""
        now = time.monotonic()
        if self.quiet or not (self.tty or gen % self.every == 0 or gen == self.total or now - self.shown >= self.SILENCE_S):
            return
        self.shown = now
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


class RunCallback(Callback):
    """Makes a single run's folder before Hydra does (conf/config.yaml, `hydra.callbacks`).

    So that a folder that cannot be made (a file in the way, a name too long, no permission, a
    full disk) is one line and exit 2 instead of Hydra's traceback, and so that a run refused
    before its first write can remove the folder it made (`made_run_dir`).
    """

    def on_run_start(self, config: Any, **kwargs: Any) -> None:
        global made_run_dir
        from omegaconf import OmegaConf

        from vsr_mj.config import ConfigError, MainConfig, check_known, check_name

        try:  # what names the folder, and keys nobody declared, before the folder exists
            check_known(OmegaConf.masked_copy(config, [k for k in config if k != "hydra"]), MainConfig)
            for key in ("morph.name", "env.name", "controller.name"):
                node = OmegaConf.select(config, key, default=None)
                if node is not None:
                    check_name(key, node)
        except ConfigError as e:
            print(f"vsr_mj.main: error: {e}", file=sys.stderr, flush=True)
            raise SystemExit(EXIT_CONFIG) from None
        run_dir = Path(str(config.hydra.run.dir))
        try:
            top = highest_to_make(run_dir)  # a refused run removes up to it
            run_dir.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            print(f"vsr_mj.main: error: {os_error(e)}", file=sys.stderr, flush=True)
            raise SystemExit(EXIT_CONFIG) from None
        made_run_dir = None if top is None else (run_dir.resolve(), top.resolve())


made_run_dir: tuple[Path, Path] | None = None  # (the run folder, the highest folder made for it) if `RunCallback` made it


def remove_if_made_and_empty(folder: Path) -> None:
    """Remove `folder`, and the parents made for it, if `RunCallback` made them and nothing was written (a refused run)."""
    if made_run_dir is not None and Path(folder).resolve() == made_run_dir[0]:
        remove_empty(*made_run_dir)


def highest_to_make(folder: Path) -> Path | None:
    """The highest folder that making `folder` with its parents creates; None where `folder` exists."""
    top = Path(folder).absolute()
    if top.exists() or top.is_symlink():
        return None
    while not top.parent.exists() and top.parent != top:
        top = top.parent
    return top


def remove_empty(folder: Path, top: Path) -> None:
    """Remove `folder`, then each parent up to `top`, while it is an empty folder."""
    here, top = Path(folder).resolve(), Path(top).resolve()
    while here.is_dir() and not any(here.iterdir()):
        here.rmdir()
        if here == top or top not in here.parents:
            break
        here = here.parent


CONFIG_FLAGS = ("--config-dir", "-cd", "--config-path", "-cp", "--config-name", "-cn")


def config_flags(argv: list[str]) -> list[tuple[str, str]]:
    """The (flag, value) pairs of Hydra's config-location flags on a command line."""
    out, i = [], 0
    while i < len(argv):
        flag, eq, value = argv[i].partition("=")
        if flag in CONFIG_FLAGS:
            if eq:
                out.append((flag, value))
            elif i + 1 < len(argv):
                out.append((flag, argv[i + 1]))
                i += 1
        i += 1
    return out


def broken_yaml(argv: list[str]) -> str | None:
    """The first YAML file of a `--config-dir` on `argv` that does not parse, as one line naming it
    and where; None if all do. Hydra would stop on it with a long traceback naming the file last."""
    import yaml

    for flag, value in config_flags(argv):
        if flag not in ("--config-dir", "-cd"):
            continue
        for path in sorted(Path(value).expanduser().rglob("*.yaml"))[:10_000]:
            try:
                yaml.safe_load(path.read_text(encoding="utf-8"))
            except (yaml.YAMLError, UnicodeDecodeError, OSError) as e:
                mark = getattr(e, "problem_mark", None)
                where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
                what = getattr(e, "problem", None) or str(e).splitlines()[0]
                return f"{path}: not valid YAML{where}: {what}; fix the file or leave its folder out of --config-dir"
    return None


def shown_config_problem(argv: list[str]) -> str | None:
    """What `config.check_main` says of the config that `--cfg` (`-c`) on `argv` would print, as one
    line; None without `--cfg`, or if the config passes (or does not compose: Hydra reports that).

    So that `--cfg job seed=-1` is the same mistake, exit 2, as the run `seed=-1` (Hydra would
    print the config and exit 0). Composes as the CLI does: `--config-dir` and `--config-name`
    are honoured; with `--config-path` nothing is checked.
    """
    from hydra._internal.utils import get_args_parser

    from vsr_mj import config

    try:
        args = get_args_parser().parse_args(argv)
    except SystemExit:  # not Hydra's command line: Hydra says what is wrong with it
        return None
    if args.cfg is None or args.help or args.hydra_help or args.multirun or args.config_path is not None:
        return None
    if args.config_dir is not None and not os.path.isdir(args.config_dir):
        return None  # Hydra's one line says so
    overrides = list(args.overrides)
    try:
        if args.config_dir is not None:  # where Hydra puts it: after the shipped configs, before `hydra.searchpath`
            overrides = _with_searchpath(overrides, f"file://{os.path.abspath(args.config_dir)}")
        cfg = config.compose(overrides, args.config_name or "config")
    except Exception:  # a composition error: Hydra reports it, as for a run (exit 1)
        return None
    try:
        config.check_main(cfg)
    except ConfigError as e:
        return str(e)
    return None


def _with_searchpath(overrides: list[str], path: str) -> list[str]:
    """`overrides` with `path` first in `hydra.searchpath` (added, or put first in the one given)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    quoted = lambda p: "'" + p.replace("\\", "\\\\").replace("'", "\\'") + "'"
    parser = OverridesParser.create()
    for i, o in enumerate(overrides):
        parsed = parser.parse_override(o)
        if parsed.get_key_element() == "hydra.searchpath" and isinstance(parsed.value(), list):
            rest = [str(p) for p in cast(list, parsed.value())]  # a list: checked just above
            return [*overrides[:i], f"hydra.searchpath=[{','.join(map(quoted, [path, *rest]))}]", *overrides[i + 1 :]]
    return [*overrides, f"hydra.searchpath=[{quoted(path)}]"]


@contextlib.contextmanager
def composed_once() -> Iterator[None]:
    """Within this block, Hydra's command line composes each config once: a run's, and in a sweep
    each job's (a composition, 0.1 to 0.25 s of CPU, is a job process's largest cost after its imports).

    - A run: Hydra composes its config first to read `hydra.mode` (`Hydra.get_mode`, as a sweep
      would), then again to run it. Here `get_mode` composes it as the run will
      (`load_configuration` in run mode, sweep overrides checked) and hands that config to the
      run's own `load_configuration` call, which is the same call. Where no config sets
      `hydra.mode`, Hydra runs with `hydra.mode=RUN` appended: that override is set on the config
      as Hydra sets what follows a composition, by Hydra's code. Where the run's composition fails
      (a sweep's `seed=0,1`, a mistake), Hydra's `get_mode` answers.
    - A sweep: vsr_mj's sweep callback composes one job of each shape before the sweep starts
      (`sweep._first_that_does_not_compose`), Hydra's sweeper every job to check it, and the
      launcher every job again for its folder, each with `load_sweep_config`. Here a job's first
      composition is kept and the others are copies of it: the same call with the same arguments
      (the sweep's config and the job's overrides).

    Anything else composes as Hydra would. The configs are the ones Hydra composes
    (tests/test_cli.py compares them).
    """
    from hydra._internal.config_loader_impl import ConfigLoaderImpl
    from hydra._internal.hydra import Hydra
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.types import RunMode

    hydras_get_mode, hydras_load_sweep_config = Hydra.get_mode, ConfigLoaderImpl.load_sweep_config

    def get_mode(self, config_name, overrides):
        loader = self.config_loader
        try:
            cfg = loader.load_configuration(config_name=config_name, overrides=list(overrides), run_mode=RunMode.RUN)
        except Exception:
            return hydras_get_mode(self, config_name, overrides)
        mode, expected = cfg.hydra.mode, list(overrides)
        if mode is None:  # what `_run_app` appends for a run
            expected.append("hydra.mode=RUN")
            ConfigLoaderImpl._apply_overrides_to_config(OverridesParser.create().parse_overrides(expected[-1:]), cfg)
            cfg.hydra.overrides.hydra.append(expected[-1])

        the_runs = (config_name, expected, RunMode.RUN, True, True)  # Hydra.run's call

        def load_configuration(config_name, overrides, run_mode, from_shell=True, validate_sweep_overrides=True):
            del loader.load_configuration  # once: the loader's own method is back
            if (config_name, list(overrides), run_mode, from_shell, validate_sweep_overrides) == the_runs:
                return cfg
            return loader.load_configuration(config_name, overrides, run_mode, from_shell, validate_sweep_overrides)

        loader.load_configuration = load_configuration
        return mode

    composed: dict[tuple[int, tuple[str, ...]], tuple[Any, Any]] = {}  # (the sweep's config, a job's overrides) -> (it, a copy)

    def load_sweep_config(self, master_config, sweep_overrides):
        key = (id(master_config), tuple(sweep_overrides))
        if key in composed:
            return copy.deepcopy(composed[key][1])
        cfg = hydras_load_sweep_config(self, master_config, sweep_overrides)
        composed[key] = (master_config, copy.deepcopy(cfg))  # the sweep's config kept: its id stays its own
        return cfg

    Hydra.get_mode = get_mode  # type: ignore[method-assign]
    ConfigLoaderImpl.load_sweep_config = load_sweep_config  # type: ignore[method-assign]
    try:
        yield
    finally:
        Hydra.get_mode = hydras_get_mode  # type: ignore[method-assign]
        ConfigLoaderImpl.load_sweep_config = hydras_load_sweep_config  # type: ignore[method-assign]
