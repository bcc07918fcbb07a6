"""The report's figures stay readable with the demo study's eight designs.

Source: the robustness issue (figures that stay readable with 8 designs: a legend outside the
axes), after a review of the HTML report. With eight runs every figure of the report has
one legend naming every run, placed beside the axes (its box overlaps no axes, so it hides
no line), and the eight designs are drawn in eight colours, consecutive designs also in
different dash patterns (pp and pp_ism, first and second, overlap in the demo study: both
0.529 m RMS).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_hex

from workbench.report.figures import FIGURES

NAMES = ("pp", "pp_ism", "pp_output_ism", "hinf_ism", "first_order_output_ism", "bsdo", "lqr_output_ism",
         "hinf_output_ism")


def _runs():
    t = np.linspace(0.0, 2.0, 201)
    runs = []
    for i, name in enumerate(NAMES):
        x = np.zeros((201, 14))
        x[:, :12] = 0.1 * (i + 1) * np.sin(t)[:, None] + 0.01 * np.arange(12)
        res = SimpleNamespace(
            t=t, x=x, u=0.01 * (i + 1) * np.ones((200, 4)), ref=np.zeros((201, 18)), wind=np.ones((200, 2)),
            diverged=False, divergence_time=None, position=x[:, 0:3], reference_position=np.zeros((201, 3)),
            position_error_norm=np.linalg.norm(x[:, 0:3], axis=1) + 1e-3,
        )
        runs.append(SimpleNamespace(name=name, result=res))
    return runs


def _overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


@pytest.mark.parametrize("key, fn", [(k, fn) for k, _, fn in FIGURES], ids=[k for k, _, _ in FIGURES])
def test_legend_beside_the_axes_with_eight_designs(key, fn):
    fig = fn(_runs())
    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw(renderer)  # the constrained layout places the legend at draw time
    assert not any(ax.get_legend() for ax in fig.axes), "a legend inside the axes hides lines"
    (legend,) = fig.legends
    labels = [t.get_text() for t in legend.get_texts()]
    if key != "wind":  # the wind figure draws the first run's wind only
        assert set(NAMES) <= set(labels)
    box = legend.get_window_extent(renderer)
    for ax in fig.axes:
        assert not _overlap(box, ax.get_window_extent(renderer)), (key, "legend over the axes")
    assert box.x1 <= fig.bbox.x1 + 1 and box.y0 >= fig.bbox.y0 - 1, (key, "legend cut off")
    if key != "wind":
        ax = fig.axes[0]
        lines = [ln for ln in ax.lines if ln.get_label() in NAMES]
        assert len({to_hex(ln.get_color()) for ln in lines}) == len(NAMES), (key, "two designs in one colour")
        dashes = [ln.get_linestyle() for ln in lines]
        assert all(a != b for a, b in zip(dashes, dashes[1:])), (key, "consecutive designs in one dash pattern")
