"""The fixed-margin figures keep every text inside the figure and clear of the others.

The static, plant and records figures are laid out with fixed margins (no constrained
layout, which is most of their drawing cost). These tests render them and check that
no title, axis label, tick label or offset text is cut by the figure's edge or runs into
another one: the failure a too small margin or gap would give (a long tick label, rotary
units, a force of thousands of newtons).
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

DATA = Path(__file__).resolve().parents[1] / "data"


def frame_texts(fig: Any) -> list[tuple[str, Any, int]]:
    """(text, window extent [px], index of its Axes or -1) of every shown title, axis label,
    tick label and offset text of a drawn figure."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    owned = [(t, -1) for t in fig.texts]  # the suptitle included
    for k, ax in enumerate(fig.axes):
        texts = [ax.title, ax._left_title, ax._right_title]
        for axis in (ax.xaxis, ax.yaxis):
            texts += [axis.label, axis.get_offset_text()]
            # The ticks the axis draws (those in view), as its draw() asks for them.
            texts += [t for tick in axis._update_ticks() for t in (tick.label1, tick.label2)]
        owned += [(t, k) for t in texts]
    shown = {id(t): (t, k) for t, k in owned if t.get_visible() and t.get_text().strip()}
    return [(t.get_text(), t.get_window_extent(renderer), k) for t, k in shown.values()]


def overlaps(a: Any, b: Any, slack: float = 1.0) -> bool:
    """Whether two boxes [px] share more than ``slack`` pixels each way."""
    return a.x0 + slack < b.x1 and b.x0 + slack < a.x1 and a.y0 + slack < b.y1 and b.y0 + slack < a.y1


def assert_texts_fit(fig: Any) -> None:
    """Every frame text inside the figure, clear of the other texts and of the other Axes."""
    width, height = fig.canvas.get_width_height()
    texts = frame_texts(fig)
    assert len(texts) > 10
    outside = [s for s, b, _ in texts if b.x0 < -1 or b.y0 < -1 or b.x1 > width + 1 or b.y1 > height + 1]
    assert not outside, f"texts cut by the figure's edge: {outside}"
    pairs = [(s, r) for i, (s, b, _) in enumerate(texts) for r, c, _ in texts[i + 1:] if overlaps(b, c)]
    assert not pairs, f"texts running into each other: {pairs}"
    boxes = [ax.bbox for ax in fig.axes]
    inside = [(s, j) for s, b, k in texts for j, box in enumerate(boxes)
              if j != k and fig.axes[j].get_visible() and overlaps(b, box)]
    assert not inside, f"texts running into another Axes: {inside}"


def test_the_check_finds_a_clipped_label() -> None:
    from ident.plotting import inch_margins, new_figure

    size = (4.0, 3.0)
    fig, axes = new_figure(size=size, margins=inch_margins(size, 1, 1, left=0.1))
    axes[0, 0].plot([0.0, 1.0], [-1234.5, 5678.9])
    axes[0, 0].set(ylabel="force [N]", xlabel="time [s]", title="t")
    with pytest.raises(AssertionError, match="cut by the figure's edge"):
        assert_texts_fit(fig)
    fig, axes = new_figure(2, 1, size=size, margins=inch_margins(size, 2, 1, left=0.8, hgap=0.1))
    for ax in axes[:, 0]:
        ax.plot([0.0, 1.0], [-1234.5, 5678.9])
        ax.set(ylabel="force [N]", xlabel="time [s]", title="t")
    with pytest.raises(AssertionError, match="running into another Axes"):
        assert_texts_fit(fig)


@pytest.mark.parametrize("scale", [1.0, 100.0])
@pytest.mark.parametrize("noise", [0.0, 0.02])
def test_static_fit_figure_texts_fit(scale: float, noise: float) -> None:
    from ident.fitting.plateaus import Plateau
    from ident.fitting.static import fit_stribeck
    from ident.models.static import stribeck_curve

    rng = np.random.default_rng(1)
    v = np.r_[np.geomspace(2e-4, 0.1, 8), -np.geomspace(2e-4, 0.1, 8)]
    F = scale * stribeck_curve(v, 20, 25, 2e-3, 2, 50) * (1 + noise * rng.standard_normal(v.size))
    result = fit_stribeck([Plateau(0, 1, 100, x, 0.0, float(f), 0.01 * scale) for x, f in zip(v, F)],
                          compare=False)
    assert_texts_fit(result.plot())


@pytest.fixture(scope="module")
def plant_fit() -> Any:
    from ident.data.loaders import load_record
    from ident.fitting.plant import fit_plant

    return fit_plant(load_record(DATA / "frf.csv"))


@pytest.mark.parametrize("axis", ["linear", "rotary"])
def test_plant_figure_texts_fit(plant_fit: Any, axis: str) -> None:
    assert_texts_fit(plant_fit.on_axis(axis).plot())


def test_plant_figure_draws_on_given_axes(plant_fit: Any) -> None:
    from ident.plotting import new_figure

    fig, axes = new_figure(3, 1)
    assert plant_fit.plot(ax=list(axes[:, 0])) is fig
    assert axes[2, 0].get_xlabel() == "frequency [Hz]"


def test_records_figure_texts_fit() -> None:
    from ident.data.loaders import load_record
    from ident.report.figures import plot_experiments

    records = [SimpleNamespace(name=p.stem.replace("_", "-"), dataset=load_record(p))
               for p in sorted(DATA.glob("*.csv"))]
    assert len(records) >= 3
    assert_texts_fit(plot_experiments(records))  # type: ignore[arg-type]


def assert_legends_clear(fig: Any) -> None:
    """Every Axes' legend inside the figure, off every Axes (so off the data) and clear of every text."""
    texts = frame_texts(fig)  # draws the figure
    renderer = fig.canvas.get_renderer()
    width, height = fig.canvas.get_width_height()
    for ax in fig.axes:
        box = ax.get_legend().get_window_extent(renderer)
        assert box.x0 >= -1 and box.y0 >= -1 and box.x1 <= width + 1 and box.y1 <= height + 1
        assert not [k for k, other in enumerate(fig.axes) if overlaps(box, other.bbox)], "a legend covers an Axes"
        assert not [s for s, b, _ in texts if overlaps(box, b)], "a legend runs into a text"


@pytest.mark.parametrize("axis", ["linear", "rotary"])
def test_records_figure_names_the_axis_kinds_units_with_legends_off_the_data(axis: str) -> None:
    from ident.data.loaders import load_record
    from ident.report.figures import plot_experiments

    rotary = axis == "rotary"
    for stem, small in (("presliding", True), ("frf", False), ("constant_velocity", False)):
        record = SimpleNamespace(name=stem, dataset=load_record(DATA / f"{stem}.csv", axis=axis))
        fig = plot_experiments([record])  # type: ignore[list-item]
        top, bottom = fig.axes
        unit = {(True, True): "urad", (True, False): "mrad", (False, True): "um", (False, False): "mm"}[rotary, small]
        assert top.get_ylabel() == f"position [{unit}]"
        assert bottom.get_ylabel() == ("torque [N m]" if rotary else "force [N]")
        assert [t.get_text() for t in bottom.get_legend().get_texts()] == [
            "motor torque" if rotary else "motor force", "true friction"]
        # alone in its figure, the presliding record's -1000 tick labels cut its y label off before
        assert_texts_fit(fig)
        assert_legends_clear(fig)
