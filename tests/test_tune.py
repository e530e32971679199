"""Gain tuning: tuned gains meet the limits and beat the defaults; impossible limits fail clearly."""

from __future__ import annotations

import json
import shlex
from dataclasses import replace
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
    assert isinstance(doc["converged"], bool) and doc["convergence"] in printed.splitlines()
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


def test_designs_far_off_the_track_are_drawn_apart_and_chosen_last(monkeypatch: pytest.MonkeyPatch) -> None:
    import ident.validation.tune as tuning
    from ident.validation.gains import DEFAULT_GAINS

    defaults = {g: float(DEFAULT_GAINS[g]) for g in ("lam", "K", "delta")}
    # K = 10 N, below the break-away force (26 N): the axis drags 2.6 mm behind on a 30 mm circle, within the
    # lost-track rule (3 mm), so within the limits; it is far off the track (peak error > 0.3 mm).
    found = tuning.evaluate_designs(scenario(), "smc-pseudo", [defaults, {**defaults, "K": 10.0}], max_chattering=0.5)
    assert [e.feasible for e in found] == [True, True] and [e.lost_track for e in found] == [False, False]
    assert [e.far_off for e in found] == [False, True]
    assert found[0].max_error < 3e-4 < found[1].max_error < 3e-3 and found[1].glitch_mean > 1e-3
    assert found[1].to_dict()["far_off"] is True and found[1].to_dict()["max_error"] == found[1].max_error
    # The figure: the far-off design in a class of its own with its rule, not among the feasible points.
    near, far = found
    ax = tuning.TuneResult("smc-pseudo", near, near, (near, far), max_chattering=0.5, force_limit=400.0).plot().axes[0]
    marked = {c.get_label(): c.get_offsets().tolist() for c in ax.collections}
    label = "within the limits but far off the track (peak error > 1 % of the move's half span)"
    assert marked[label] == [[far.chattering, far.glitch_mean * 1e6]]
    assert marked["feasible"] == [[near.chattering, near.glitch_mean * 1e6]]
    # The search takes a design near the track before a far-off one with a smaller glitch (a steady lag
    # has small glitches), and a far-off one only when no other is feasible; the report marks it then.
    steady = replace(far, gains={**far.gains, "lam": 1.0}, glitch_mean=near.glitch_mean / 10)

    def fake(sc, controller, designs, *args, **kwargs):
        return [steady if abs(d["K"] - defaults["K"] / 4.0) < 1e-9 else replace(near, gains=dict(d)) for d in designs]

    monkeypatch.setattr(tuning, "evaluate_designs", fake)
    chosen = tuning.tune(scenario(), "smc-pseudo", max_chattering=0.5)
    assert steady in chosen.designs and min(chosen.designs, key=lambda e: e.glitch_mean) == steady
    assert not chosen.best.far_off and chosen.best.glitch_mean == near.glitch_mean
    monkeypatch.setattr(tuning, "evaluate_designs", lambda sc, c, designs, *a, **k: [steady for _ in designs])
    only = tuning.tune(scenario(), "smc-pseudo", max_chattering=0.5)
    assert only.best.far_off and "(far off the track: peak error > 1 % of the move's half span)" in only.report()


def _fake_glitch(monkeypatch: pytest.MonkeyPatch, glitch, gain: str = "bandwidth") -> None:
    """Replace the simulation by a glitch [m] of one gain alone (every design feasible)."""
    import ident.validation.tune as tuning

    def fake(sc, controller, designs, *args, **kwargs):
        return [tuning.Evaluation(dict(d), glitch(d[gain]), 0.1, 50.0, 1e-7, True) for d in designs]

    monkeypatch.setattr(tuning, "evaluate_designs", fake)


def test_the_search_goes_on_while_it_still_improves(monkeypatch: pytest.MonkeyPatch) -> None:
    import math

    from ident.validation.tune import REFINE_ROUNDS

    # The least glitch at 400 Hz: the grid's best is its edge (120 Hz) and each of the first REFINE_ROUNDS
    # rounds steps up by 4^(1/8) (to 339 Hz), still improving; the search must go on to 404 Hz.
    _fake_glitch(monkeypatch, lambda bw: 1e-6 * (1.0 + math.log(bw / 400.0) ** 2))
    result = tune(scenario(), "pid")
    step = 4.0 ** (1 / 8)
    assert result.gains["bandwidth"] == pytest.approx(120.0 * step ** 7, rel=1e-12)
    assert result.converged and result.convergence.startswith("converged: no neighbour")
    # one more round up, then one that improves on neither neighbour
    assert f"after {REFINE_ROUNDS + 2} refinement rounds" in result.convergence
    # both neighbours of the tuned design at the last step were tried, and are worse
    tried = {round(e.gains["bandwidth"], 6): e.glitch_mean for e in result.designs}
    for f in (step, 1 / step):
        assert tried[round(result.gains["bandwidth"] * f, 6)] > result.best.glitch_mean
    doc = result.to_dict()
    assert doc["converged"] is True and doc["convergence"] == result.convergence
    assert result.convergence in result.report().splitlines()


def test_a_search_stopped_at_a_bound_or_at_its_last_round_says_it_did_not_converge(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from ident.validation.tune import EDGE, MAX_REFINE_ROUNDS

    # Ever better with the bandwidth: the search stops at the sample time's bound (10 samples per period of
    # the 2e-4 s sample time: 500 Hz), never beyond it, and says so.
    _fake_glitch(monkeypatch, lambda bw: 1e-6 * 100.0 / bw)
    result = tune(scenario(), "pid")
    assert result.gains["bandwidth"] == pytest.approx(500.0, rel=1e-12)
    assert max(e.gains["bandwidth"] for e in result.designs) == result.gains["bandwidth"]
    assert not result.converged
    assert result.convergence == (f"{EDGE}: bandwidth 500 Hz at its bound 500 Hz (10 samples per period at the "
                                  "0.0002 s sample time); the search goes no further, a better design may lie "
                                  "beyond it")
    assert result.convergence in result.report().splitlines()
    assert result.to_dict()["converged"] is False and result.to_dict()["convergence"] == result.convergence
    assert "(not converged" in result.plot().axes[0].get_title()
    # Ever better with a lower bandwidth (no bound below): the search ends at its last round, still improving.
    _fake_glitch(monkeypatch, lambda bw: 1e-6 * bw)
    result = tune(scenario(), "pid")
    assert len(result.designs) == 10 + 2 * MAX_REFINE_ROUNDS
    assert result.gains["bandwidth"] == min(e.gains["bandwidth"] for e in result.designs)
    assert not result.converged and result.convergence.startswith(
        f"{EDGE}: the mean glitch still fell at the last of the {MAX_REFINE_ROUNDS} refinement rounds")


@pytest.mark.parametrize("controller, gain", [("pid", "bandwidth"), ("cascade", "bandwidth"), ("emps", "kp"),
                                              ("smc-pseudo", "lam")])
def test_the_tuned_loop_stays_within_validates_sample_time_rule(monkeypatch: pytest.MonkeyPatch, controller: str,
                                                                gain: str) -> None:
    import warnings

    from ident.validation.build import check_sampling, loop_bandwidths

    # Ever better with the gain of the controller's fastest loop: the search ends at its bound, which
    # validate's sample-time check of that loop (a cascade's velocity loop at 4 x its bandwidth, the EMPS
    # law's kp / (2 pi)) must accept, and a design 1 % beyond it must not.
    _fake_glitch(monkeypatch, lambda value: 1e-6 / value, gain)
    sc = scenario()
    result = tune(sc, controller)
    assert not result.converged and "at its bound" in result.convergence
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_sampling(sc.sample_time, loop_bandwidths([RunSpec(controller, gains=result.gains)]))
    beyond = {**result.gains, gain: 1.01 * result.gains[gain]}
    with pytest.warns(Warning, match="slow for the loop"):
        check_sampling(sc.sample_time, loop_bandwidths([RunSpec(controller, gains=beyond)]))


def test_a_slow_sample_time_keeps_the_grid_within_the_bound(monkeypatch: pytest.MonkeyPatch) -> None:
    # At 1 ms a cascade's bandwidth is bounded at 25 Hz (its velocity loop at 100 Hz), below its 30 Hz
    # default: the grid's values past it are taken at it, the defaults stay a reference row only, and the
    # tuned design keeps validate's sample-time rule.
    _fake_glitch(monkeypatch, lambda value: 1e-6 / value)
    design = DesignModel(mass=20.0, damping=0.0, friction=GMS())
    sc = make_scenario(design, AxisPlant(mass=20.0, friction=GMS()), replace(SHORT, sample_time=1e-3)).scenario
    result = tune(sc, "cascade")
    assert result.gains["bandwidth"] == pytest.approx(25.0, rel=1e-12)
    assert max(e.gains["bandwidth"] for e in result.designs if e is not result.default) <= 25.0 * (1 + 1e-12)
    assert "the defaults are past their bound (bandwidth 30 > 25 Hz), a reference only" in result.search
