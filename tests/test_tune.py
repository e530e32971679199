"""Gain tuning: tuned gains meet the limits and beat the defaults; impossible limits fail clearly."""

from __future__ import annotations

import json
import shlex
from pathlib import Path

import pytest

from ident.cli import main
from ident.errors import FitError, InputError
from ident.modelfile import model_from_dict, model_to_dict, parameter_uncertainty
from ident.models import GMS, AxisPlant
from ident.validation.build import ScenarioOptions, make_scenario
from ident.validation.monte_carlo import PlantUncertainty, draw_plants
from ident.validation.scenario import DesignModel, RunSpec, run_validation
from ident.validation.tune import check_limits, tune

SHORT = ScenarioOptions(frequency=0.5, duration=0.5, sample_time=2e-4)


def scenario(force_limit: float = 400.0):
    design = DesignModel(mass=20.0, damping=0.0, friction=GMS())
    return make_scenario(design, AxisPlant(mass=20.0, friction=GMS(), force_limit=force_limit), SHORT).scenario


def test_tuned_gains_meet_the_limits_and_beat_the_defaults() -> None:
    sc = scenario()
    result = tune(sc, "pid", max_chattering=0.2)
    assert result.best.feasible and result.best.chattering <= 0.2
    assert result.best.glitch_mean < result.default.glitch_mean
    # The tuned figures are those of a plain validation run with the tuned gains.
    plain = run_validation(sc, [RunSpec("pid", gains=result.gains)]).runs["pid"].metrics
    assert plain.glitch_mean == pytest.approx(result.best.glitch_mean, rel=1e-12)
    assert plain.chattering <= 0.2
    doc = result.to_dict()
    assert doc["controller"] == "pid" and set(doc["gains"]) == {"bandwidth"}
    assert doc["metrics"]["glitch_mean"] == result.best.glitch_mean
    assert len(result.plot().axes) == 1


def test_robust_tuning_on_drawn_plants() -> None:
    sc = scenario()
    mf = model_from_dict(model_to_dict(GMS(), plant={"mass": 20.0}, stderr={"F_c": 0.5, "k": [1e6] * 4}))
    plants = draw_plants(PlantUncertainty(mf, parameter_uncertainty(mf), 0.5), sc.plant, 3, seed=2)
    result = tune(sc, "pid", plants=plants)
    assert result.robust == 3 and result.best.feasible
    assert result.best.glitch_mean <= result.default.glitch_mean


def test_limits_no_gain_can_meet_fail_with_the_best_reached() -> None:
    with pytest.raises(FitError, match=r"lowest chattering reached without saturation is .* \(limit 1e-06 N"):
        tune(scenario(), "pid", max_chattering=1e-6)


def test_limits_impossible_on_their_face_are_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(InputError, match="max_chattering"):
        check_limits("pid", -1.0, 400.0)
    with pytest.raises(InputError, match="controller"):
        check_limits("lqr", 1.0, 400.0)
    with pytest.raises(InputError, match="limited to 5.0 N"):  # the reference alone needs more
        tune(scenario(force_limit=5.0), "pid")
    assert main(["tune", "--controller", "pid", "--max-chattering", "0", "--out", str(tmp_path / "t")]) == 2
    assert main(["tune", "--controller", "pid", "--robust", "0", "--out", str(tmp_path / "t")]) == 2
    # a --plot that is the folder's own figure, or of an unknown kind, before any work
    assert main(["tune", "--controller", "pid", "--out", str(tmp_path / "t"), "--plot",
                 str(tmp_path / "t" / "tune.png")]) == 2
    assert main(["tune", "--controller", "pid", "--out", str(tmp_path / "t"), "--plot", str(tmp_path / "a.txt")]) == 2
    assert not (tmp_path / "t").exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 4 and "is the same file as --out tune.png" in err[2] and "--plot" in err[3]


def test_cli_writes_tuned_json_and_the_validate_command(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from ident.modelfile import write_model

    model = tmp_path / "gms.json"
    write_model(model, model_to_dict(GMS(), plant={"mass": 20.0, "damping": 0.0}))
    out = tmp_path / "t"
    assert main(["tune", "--controller", "pid", "--model", str(model), "--plant-params", str(model),
                 "--frequency", "0.5", "--duration", "0.5", "--sample-time", "2e-4", "--out", str(out),
                 "--plot", str(tmp_path / "tune.svg")]) == 0
    doc = json.loads((out / "tuned.json").read_text())
    assert {"controller", "gains", "metrics"} <= set(doc)
    assert (out / "tune.png").stat().st_size > 1000 and (tmp_path / "tune.svg").read_text().startswith("<?xml")
    printed = capsys.readouterr().out
    assert "reproduce: ident validate" in printed and f"--bandwidth {doc['gains']['bandwidth']!r}" in printed
    # the command, run as written, gives the tuned figures (the gains to every digit)
    args = shlex.split(doc["command"])[1:]
    assert main([*args, "--out", str(tmp_path / "v")]) == 0
    metrics = json.loads((tmp_path / "v" / "metrics.json").read_text())["pid"]
    assert metrics["glitch_mean"] == pytest.approx(doc["metrics"]["glitch_mean"], rel=1e-12)
    assert metrics["chattering"] == pytest.approx(doc["metrics"]["chattering"], rel=1e-12)
    assert main(["tune", "--controller", "pid", "--model", str(model), "--plant-params", str(model),
                 "--frequency", "0.5", "--duration", "0.5", "--sample-time", "2e-4", "--max-chattering", "1e-6",
                 "--out", str(tmp_path / "u")]) == 1


def test_designs_that_lose_the_track_are_never_feasible() -> None:
    from ident.validation.gains import DEFAULT_GAINS
    from ident.validation.tune import evaluate_designs

    defaults = {g: float(DEFAULT_GAINS[g]) for g in ("lam", "K", "delta")}
    # K far below the static friction: the axis sticks; the last one's glitches are small, its error is the circle
    designs = [defaults, {**defaults, "K": 1.0}, {**defaults, "K": 0.1, "lam": 10.0}]
    found = evaluate_designs(scenario(), "smc-pseudo", designs, max_chattering=0.5)
    assert [e.lost_track for e in found] == [False, True, True]
    assert [e.feasible for e in found] == [True, False, False]
    assert found[2].glitch_mean < 2 * found[0].glitch_mean and found[2].chattering < found[0].chattering
