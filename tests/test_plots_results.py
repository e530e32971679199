"""What the result figures show: legends, axis labels and scales, panels (no pixel comparisons)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA, FITTING = ROOT / "data", ROOT / "fitting"


def legend_texts(ax: Any) -> list[str]:
    legend = ax.get_legend()
    return [] if legend is None else [t.get_text() for t in legend.get_texts()]


@pytest.fixture(scope="module")
def plant_fit_with_map() -> Any:
    from ident.data.loaders import load_record
    from ident.fitting.plant import fit_plant
    from ident.modelfile import read_model

    static = read_model(FITTING / "static.json").model
    return fit_plant(load_record(DATA / "frf.csv"), static=static, static_source="static.json")


def test_plant_figure_names_the_apparent_damping_and_the_plants(plant_fit_with_map: Any) -> None:
    fit = plant_fit_with_map
    fig = fit.plot()
    magnitude, coherence = fig.axes[0], fig.axes[2]
    label = next(t for t in legend_texts(magnitude) if t.startswith("fit:"))
    assert f"apparent damping {fit.apparent_damping.value:.3g}" in label
    assert f"friction slope {fit.friction_slope:.3g} included" in label
    assert coherence.get_ylabel() == "coherence [-]"
