"""The figure writer and the trajectory plot: formats, sizes, the data drawn."""

import io

import matplotlib
import numpy as np
from PIL import Image

from vsr_mj.views import plots

COM = np.stack([np.linspace(0.0, 0.02, 201), np.zeros(201), 0.005 + 1e-3 * np.sin(np.linspace(0, 6, 201))], axis=1)


def test_save_figure_writes_each_format_named_by_its_suffix_and_closes_the_figure(tmp_path):
    plt = plots.pyplot()
    assert matplotlib.get_backend().lower() == "agg"
    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot([0, 1], [1, 0])
    expected = io.BytesIO()
    fig.savefig(expected, format="png", dpi=50)
    paths = plots.save_figure(fig, [tmp_path / "f.png", tmp_path / "f.svg", tmp_path / "f.pdf"], dpi=50)
    assert paths == [tmp_path / "f.png", tmp_path / "f.svg", tmp_path / "f.pdf"]
    assert paths[0].read_bytes() == expected.getvalue() and Image.open(paths[0]).size == (150, 100)
    assert b"<svg" in paths[1].read_bytes()[:500] and paths[2].read_bytes().startswith(b"%PDF")
    assert not plt.fignum_exists(fig.number)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.pdf", "f.png", "f.svg"]  # no temporary file left


def test_trajectory_plot_is_a_png_of_the_asked_size_with_the_data(tmp_path):
    plot = plots.write_trajectory_plot(COM, 1e-3, tmp_path / "plot.png", width=640, height=400, title="worm")
    assert plot == tmp_path / "plot.png" and Image.open(plot).size == (640, 400) and Image.open(plot).format == "PNG"
    fig = plots.trajectory_figure(COM, 1e-3)
    ax_x, ax_z = fig.axes
    np.testing.assert_array_equal(ax_x.lines[0].get_ydata(), COM[:, 0] * 1e3)
    np.testing.assert_array_equal(ax_z.lines[0].get_ydata(), COM[:, 2] * 1e3)
    np.testing.assert_allclose(ax_x.lines[0].get_xdata(), np.arange(len(COM)) * 1e-3)
    plots.pyplot().close(fig)
