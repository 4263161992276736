"""Matplotlib figures to files: the one figure writer, headless, and the CoM trajectory plot."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from vsr_mj.system import records


def pyplot():
    """`matplotlib.pyplot` on the headless Agg backend (no display needed)."""
    # lazy: matplotlib costs ~0.3 s to import, and the backend is only switched once a figure is drawn
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, paths: Path | Sequence[Path], dpi: int = 100) -> list[Path]:
    """Write `fig` to each of `paths` (atomically, `records.write_bytes`) and close it.

    Args:
        fig: a matplotlib Figure.
        paths: one file or several; each file's suffix names its format (`.png`, `.svg`, `.pdf`).
        dpi: dots per inch (a figsize of (w, h) inches is w * dpi x h * dpi pixels).

    Returns:
        The paths written, in order.
    """
    paths = [Path(paths)] if isinstance(paths, (str, Path)) else [Path(p) for p in paths]
    try:
        data = []
        for p in paths:
            buf = io.BytesIO()
            fig.savefig(buf, format=p.suffix.lstrip(".").lower() or "png", dpi=dpi)
            data.append(buf.getvalue())
    finally:
        pyplot().close(fig)
    return [records.write_bytes(p, b) for p, b in zip(paths, data)]


def trajectory_figure(com: np.ndarray, dt: float, width: int = 800, height: int = 500, title: str = ""):
    """The CoM's x and z over time, two panels (the paper's Figure 4).

    Args:
        com: (n_sim + 1, 3) CoM positions (m).
        dt: control period (s), the time between rows of `com`.
        width, height: the figure's size in pixels (at 100 dpi).
        title: above the top panel, if given.

    Returns:
        A matplotlib Figure: x (mm) on top, z (mm) below, against time (s).
    """
    plt = pyplot()
    t = np.arange(len(com)) * dt
    fig, (ax_x, ax_z) = plt.subplots(2, 1, sharex=True, figsize=(width / 100, height / 100), dpi=100)
    ax_x.plot(t, com[:, 0] * 1e3, color="tab:red")
    ax_x.set_ylabel("x of the CoM (mm)")
    ax_z.plot(t, com[:, 2] * 1e3, color="tab:blue")
    ax_z.set_ylabel("z of the CoM (mm)")
    ax_z.set_xlabel("time (s)")
    for ax in (ax_x, ax_z):
        ax.grid(alpha=0.3)
    if title:
        ax_x.set_title(title)
    fig.tight_layout()
    return fig


def write_trajectory_plot(com: np.ndarray, dt: float, path: Path, width: int = 800, height: int = 500, title: str = "") -> Path:
    """`trajectory_figure` as a PNG of width x height pixels at `path`; return it."""
    return save_figure(trajectory_figure(com, dt, width, height, title), Path(path), dpi=100)[0]
