"""``warm_figures`` loads what every child would load (matplotlib's Agg drawing, the font) and changes
no figure made after it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PROBE = """
import sys
import numpy as np
assert "matplotlib" not in sys.modules
from ident.fileio import figure_bytes, warm_figures
from ident.plotting import new_figure

def made():
    fig, axes = new_figure(size=(3.0, 2.0))
    axes[0, 0].plot(np.arange(50.0), np.sin(np.arange(50.0)), label="a")
    axes[0, 0].set(title="t", xlabel="time [s]")
    axes[0, 0].legend()
    return figure_bytes(fig, "png", 60)

if sys.argv[1] == "warm":
    warm_figures()
from matplotlib import font_manager
agg = int("matplotlib.backends.backend_agg" in sys.modules)
fonts = font_manager._get_font.cache_info().currsize
print(agg, fonts, made().hex())
"""


def probe(how: str) -> list[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-c", PROBE, how], cwd=ROOT, capture_output=True, text=True, check=True,
                          env=env).stdout.split()


def test_warm_figures_loads_the_drawing_and_changes_no_figure() -> None:
    agg, fonts, warm = probe("warm")
    assert agg == "1"
    assert int(fonts) >= 1
    cold_agg, cold_fonts, cold = probe("cold")
    assert (cold_agg, cold_fonts) == ("0", "0")  # the probe can tell a warmed process from a cold one
    assert warm == cold
