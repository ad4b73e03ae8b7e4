"""io.artefacts.write_png: a figure laid out by tight_layout() is drawn once, to the same pixels
as matplotlib's own savefig (which draws it twice: the placeholder layout engine that
tight_layout() leaves behind triggers a layout pre-draw that lays out nothing)."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.layout_engine import PlaceHolderLayoutEngine  # noqa: E402
from PIL import Image  # noqa: E402

from qrmuscle.io.artefacts import read_provenance, write_png  # noqa: E402


def _figure(layout=None):
    fig, axes = plt.subplots(1, 2, figsize=(5, 2.5), layout=layout)
    x = np.linspace(0.0, 1.0, 50)
    for ax in axes:
        ax.plot(x, np.sin(7 * x), label="sin")
        ax.set_xlabel("a long label $x_\\mathrm{max}$")
        ax.legend(loc="best")
    fig.suptitle("a title")
    if layout is None:
        fig.tight_layout()
    return fig


def _count_draws(monkeypatch):
    calls = []
    orig = Figure.draw

    def draw(self, renderer):
        calls.append(1)
        return orig(self, renderer)

    monkeypatch.setattr(Figure, "draw", draw)
    return calls


def test_tight_layout_figure_drawn_once_same_pixels(tmp_path, monkeypatch):
    ref = _figure()
    assert type(ref.get_layout_engine()) is PlaceHolderLayoutEngine
    calls = _count_draws(monkeypatch)
    ref.savefig(tmp_path / "ref.png", format="png", dpi=150, metadata={"Software": None})
    assert len(calls) == 2  # matplotlib's pre-draw plus the draw
    plt.close(ref)
    calls.clear()
    fig = _figure()
    write_png(fig, tmp_path / "out.png", {"x": 1})
    assert len(calls) == 1
    plt.close(fig)
    a = np.asarray(Image.open(tmp_path / "ref.png"))
    b = np.asarray(Image.open(tmp_path / "out.png"))
    assert a.shape == b.shape and np.array_equal(a, b)
    assert read_provenance(tmp_path / "out.png") == {"x": 1}


def test_constrained_layout_keeps_its_pre_draw(tmp_path, monkeypatch):
    """Constrained layout needs the pre-draw (it lays the figure out there): kept."""
    calls = _count_draws(monkeypatch)
    fig = _figure("constrained")
    write_png(fig, tmp_path / "cl.png", {})
    assert len(calls) == 2
    plt.close(fig)
