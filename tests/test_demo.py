"""`ident demo` end to end: every stage writes its file and the report holds them all."""

from __future__ import annotations

import json
import re
from pathlib import Path

from ident.cli import main


def test_demo_runs_the_whole_pipeline(tmp_path: Path, capsys) -> None:
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out)]) == 0
    for name in ("data/constant_velocity.csv", "data/presliding.truth.json", "fitting/static.json",
                 "fitting/plant.json", "fitting/gms.json", "validation/circle/metrics.json",
                 "validation/circle-mismatch/metrics.json"):
        assert (out / name).exists(), name
    page = (out / "report.html").read_text()
    # Self-contained: the six figures (records, static, plant, GMS, two circle tests) embedded.
    assert len(re.findall(r"<img [^>]*src='data:image/png;base64,", page)) == 6
    assert "src='http" not in page and 'src="http' not in page
    assert "was not produced" not in page
    metrics = json.loads((out / "validation/circle/metrics.json").read_text())
    assert list(metrics) == ["pid", "smc", "smc-pseudo", "smc-pseudo+ff"]
    # The friction compensation question the workbench answers: SMC and feedforward reduce the glitch.
    assert metrics["smc"]["glitch_reduction_pct"] > 50
    assert metrics["smc-pseudo+ff"]["glitch_mean"] < metrics["smc-pseudo"]["glitch_mean"]
    # Fitted static parameters sit close to the truth the report compares them with.
    static = json.loads((out / "fitting/static.json").read_text())["parameters"]
    assert abs(static["F_c"]["value"] - 20.0) < 0.1
