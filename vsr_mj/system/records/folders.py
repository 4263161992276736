"""One writer per folder (a lock, no links), and what a folder may hold before a run writes into it."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import yaml

from vsr_mj.system.records.reading import (
    read_bytes,
    read_json,
    read_yaml,
)
from vsr_mj.system.records.writing import (
    BEST,
    CHECKPOINT,
    CONFIG,
    HISTORY,
    HISTORY_COLUMNS,
    RESULT,
    TRAJECTORIES,
    VALIDATION,
    RecordError,
    _umask,
)

# ---------------------------------------------------------------------------- one writer per folder
LOCK = ".vsr_mj.lock"  # in a run (or sweep) folder while a process writes it


class FolderRefused(RecordError):
    """A folder vsr_mj will not write: another live process holds its lock, or it holds a link."""


class FolderBusy(FolderRefused):
    """Another live process holds the folder's lock."""


def links_in(folder: Path) -> list[Path]:
    """The symbolic links directly in `folder` and in its `.hydra/`: where a write would follow one."""
    out = []
    for d in (folder, folder / ".hydra"):
        if d.is_dir() and not d.is_symlink():
            out += sorted(p for p in d.iterdir() if p.is_symlink())
    return out


class FolderLock:
    """An exclusive lock on a folder: one writer at a time, released by the kernel if it dies.

    The lock is an `flock` on `folder/.vsr_mj.lock`, which also holds the holder's pid, host,
    start time and command line (for the error another process gets). A lock file left by a
    killed process is not trusted: no live process holds its `flock`, so the next run takes it
    over (`stale` then describes the dead holder). Use as a context manager.

    A folder with a link in it (or in its `.hydra/`) is refused (`FolderRefused`, naming the
    link): nothing vsr_mj writes goes through a link it did not make, so a planted `main.log`,
    `.vsr_mj.lock` or `.hydra` cannot make it overwrite or append to a file elsewhere. The folder
    itself may be a link (an `outputs/` on another disk).
    """

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.path = self.folder / LOCK
        self.stale: str | None = None
        self._fd: int | None = None

    def acquire(self) -> FolderLock:
        import fcntl
        import socket
        import sys
        import time

        self.folder.mkdir(parents=True, exist_ok=True)
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o666 & ~_umask())
            except OSError as e:
                why = "is a link; remove it" if self.path.is_symlink() else f"cannot be opened ({e.strerror})"
                raise FolderRefused(f"{self.folder}: its lock file {self.path.name} {why}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _holder(fd)
                os.close(fd)
                raise FolderBusy(
                    f"{self.folder} is being written by another process ({holder}); wait for it to finish or "
                    "choose another folder (hydra.run.dir / hydra.sweep.dir)"
                ) from None
            except OSError as e:
                os.close(fd)
                raise FolderBusy(f"{self.folder}: cannot lock {self.path.name} ({e})") from None
            try:  # a holder that released the lock meanwhile unlinked this file: lock the new one
                if os.stat(self.path).st_ino == os.fstat(fd).st_ino:
                    break
            except FileNotFoundError:
                pass
            os.close(fd)
        self._fd = fd
        links = links_in(self.folder)
        if links:
            self.release()
            raise FolderRefused(
                f"{self.folder}: holds {', '.join(f'{p.relative_to(self.folder)} (a link to {os.readlink(p)})' for p in links[:3])}"
                f"{' and more' if len(links) > 3 else ''}; vsr_mj writes nothing through a link: remove it, or choose another folder"
            )
        previous = _holder(fd)
        self.stale = previous if previous != "unknown" else None
        for d in self.folder.glob(".*.tmp"):  # `atomic_path`'s folders left by a killed writer: ours, and no one writes now
            if d.is_dir() and not d.is_symlink():
                shutil.rmtree(d, ignore_errors=True)
        me = {"pid": os.getpid(), "host": socket.gethostname(), "since": time.strftime("%Y-%m-%d %H:%M:%S"), "argv": sys.argv}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(me).encode(), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)  # before unlocking: see acquire's inode check
        finally:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def _holder(fd: int) -> str:
    """Who wrote the lock file open at `fd`: "pid 123 on host since ... (argv)", or "unknown"."""
    try:
        info = json.loads(os.pread(fd, 65536, 0) or b"null")
        argv = " ".join(str(a) for a in info.get("argv", []))[:200]
        return f"pid {info['pid']} on {info['host']} since {info['since']}: {argv}"
    except (ValueError, TypeError, KeyError, AttributeError, OSError):
        return "unknown"


# What a run writes into its folder, by name, and how each is recognised as vsr_mj's own: a new
# run replaces only files that are (a user's file of the same name is refused, not replaced).
_MAGIC = {"trajectory.png": b"\x89PNG", "strip.png": b"\x89PNG", TRAJECTORIES: b"PK\x03\x04"}


def _ours(path: Path) -> bool:
    name = path.name
    try:
        if not path.is_file() or path.is_symlink():
            return False
        if name in _MAGIC:
            with open(path, "rb") as f:
                return f.read(len(_MAGIC[name])) == _MAGIC[name]
        if name == "video.mp4":
            with open(path, "rb") as f:
                return f.read(12)[4:8] == b"ftyp"
        if name == HISTORY:
            with open(path, "rb") as f:
                return f.readline().rstrip(b"\r\n") == ",".join(HISTORY_COLUMNS).encode()
        if path.parent.name == ".hydra":  # Hydra's own files: YAML (with interpolations), a mapping or the overrides' list
            d = yaml.safe_load(read_bytes(path).decode("utf-8"))
            return isinstance(d, list if name == "overrides.yaml" else dict)
        if name == CONFIG:
            return {"morph", "controller", "ea"} <= set(read_yaml(path))
        if name in (BEST, RESULT, VALIDATION, CHECKPOINT):
            return isinstance(read_json(path), dict)
    except (OSError, RecordError, ValueError, yaml.YAMLError):
        return False
    return True


RUN_FILES = (CONFIG, HISTORY, BEST, VALIDATION, TRAJECTORIES, RESULT, "trajectory.png", "video.mp4", "strip.png")
HYDRA_FILES = (".hydra/config.yaml", ".hydra/hydra.yaml", ".hydra/overrides.yaml")


def not_ours(folder: Path) -> list[str]:
    """The files of a run folder that a new run would replace and that vsr_mj did not write (relative names)."""
    folder = Path(folder)
    return [
        name for name in (*RUN_FILES, *HYDRA_FILES) if (folder / name).exists() or (folder / name).is_symlink() if not _ours(folder / name)
    ]
