"""Choose MuJoCo's OpenGL backend before `mujoco` is first imported: headless EGL by default.

MuJoCo reads MUJOCO_GL once, when it is imported, and refuses to import at all with a value it
does not know or a backend whose library is missing (osmesa without libOSMesa). vsr_mj's package
`__init__` calls `configure()` first thing, so:

* MUJOCO_GL unset: EGL if its library loads (NVIDIA's on a GPU server, Mesa's software renderer
  elsewhere), else OSMesa, else rendering is off;
* MUJOCO_GL set: that backend if it can load, else rendering is off.

With rendering off, MUJOCO_GL becomes `disabled` for this process, so simulation, evolution and
every other record still work, and `require()` raises `RenderBackendError` saying which backends
were tried, why each failed, and what to install.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import os
import sys

_LIBS = {
    "egl": ("libEGL.so.1", "EGL", "libEGL (Debian/Ubuntu: apt-get install libegl1; with Mesa's software renderer: libegl-mesa0)"),
    "osmesa": ("libOSMesa.so.8", "OSMesa", "libOSMesa (Debian/Ubuntu: apt-get install libosmesa6)"),
    "glx": ("libGL.so.1", "GL", "libGL and a display (apt-get install libgl1; set DISPLAY)"),
    "glfw": ("libGL.so.1", "GL", "libGL, the glfw package and a display"),
}
_VALID = set(_LIBS) | {"disable", "disabled", "off", "false", "0", "enable", "enabled", "on", "true", "1", ""}

REQUESTED: str | None = None  # MUJOCO_GL as the user set it (None: unset)
BACKEND: str | None = None  # the backend chosen, or None when rendering is off
TRIED: list[tuple[str, str]] = []  # (backend, why it failed)


class RenderBackendError(RuntimeError):
    """No OpenGL backend can render off-screen in this process."""


def _loads(backend: str) -> str | None:
    """None if the backend's library loads, else the reason it does not."""
    soname, short, _ = _LIBS[backend]
    try:
        ctypes.CDLL(soname)
        return None
    except OSError:
        found = ctypes.util.find_library(short)
        if found:
            try:
                ctypes.CDLL(found)
                return None
            except OSError as e:
                return f"{found} does not load ({e})"
        return f"{soname} not found"


def configure() -> None:
    """Set MUJOCO_GL for this process (idempotent; see the module docstring)."""
    global REQUESTED, BACKEND
    if BACKEND is not None or TRIED:
        return
    os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")  # no writes to ~/.cache
    # PyOpenGL (imported by mujoco) logs an INFO line about an optional module at import.
    logging.getLogger("OpenGL.acceleratesupport").setLevel(logging.WARNING)
    REQUESTED = os.environ.get("MUJOCO_GL")
    if "mujoco" in sys.modules:  # too late to choose: record what mujoco has
        BACKEND = (REQUESTED or "glfw").lower().strip()
        return
    wanted = REQUESTED.lower().strip() if REQUESTED is not None else None
    if wanted is not None and wanted not in _VALID:
        TRIED.append((wanted, f"MUJOCO_GL={REQUESTED!r} is not a backend MuJoCo knows (egl, osmesa, glx, glfw)"))
    elif wanted in ("disable", "disabled", "off", "false", "0"):
        TRIED.append((wanted, "rendering disabled by MUJOCO_GL"))
    else:
        candidates = ["egl", "osmesa"] if wanted is None else ["glfw" if wanted in ("", "1", "on", "true", "enable", "enabled") else wanted]
        for backend in candidates:
            why = _loads(backend)
            if why is None:
                BACKEND = backend
                os.environ["MUJOCO_GL"] = backend
                return
            TRIED.append((backend, why))
    os.environ["MUJOCO_GL"] = "disabled"


def require() -> str:
    """Return the backend in use, or raise RenderBackendError saying what was tried and what to install."""
    if BACKEND is not None:
        return BACKEND
    raise RenderBackendError(failure_message())


def failure_message(extra: str = "") -> str:
    lines = ["no OpenGL backend can render off-screen here; tried:"]
    for backend, why in TRIED:
        hint = f"; needs {_LIBS[backend][2]}" if backend in _LIBS else ""
        lines.append(f"  MUJOCO_GL={backend}: {why}{hint}")
    if extra:
        lines.append(f"  {extra}")
    lines.append(
        "Unset MUJOCO_GL to let vsr_mj use EGL (NVIDIA's driver on a GPU server, Mesa's software renderer "
        "elsewhere), or install one of the libraries above. Simulation and the other run records do not need it."
    )
    return "\n".join(lines)
