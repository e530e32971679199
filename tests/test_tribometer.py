"""The real tribometer record (data/tribometer/test_data_2.txt): fit-static and fit-gms end to end.

A reciprocating pin-on-flat record at one sliding speed (about 0.25 mm/s, 0.24 mm stroke,
a 1 s dwell at each end) with friction measured directly (data/tribometer/SOURCE.md). No
reference parameters exist for it, so the checks are against the data themselves: the
static fit must see that one speed cannot separate viscous from Coulomb friction and give
the friction level, which must match the median friction measured in steady sliding; the
GMS (elements positive, sum W = that level) must predict the friction better than LuGre
and than the static map, on the fit half and on the held-out second half.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ident.cli import main
from ident.data.loaders import load_tribometer
from ident.fitting.gms import fit_gms, measured_friction
from ident.fitting.static import fit_static

PATH = Path(__file__).resolve().parents[1] / "data" / "tribometer" / "test_data_2.txt"
pytestmark = pytest.mark.skipif(not PATH.exists(), reason=f"{PATH} not found")


@pytest.fixture(scope="module")
def record():
    return load_tribometer(PATH)


def sliding_median(dataset) -> float:
    """Median |friction| in steady sliding: the far half of each stroke (past the pre-sliding
    range, which is about 0.12 mm of travel here), at the sliding speed, before the stroke end."""
    from ident.data.dataset import derivatives

    t, x, F = dataset.time, dataset.position, dataset.friction
    v, _ = derivatives(t, x)
    mid, half = 0.5 * (x.max() + x.min()), 0.5 * (x.max() - x.min())
    speed = np.percentile(np.abs(v), 90)
    far = np.where(v > 0, x - mid, mid - x)
    steady = (np.abs(v) > 0.9 * speed) & (far > 0.1 * half) & (far < 0.8 * half)
    assert steady.sum() > 1000
    return float(np.median(np.abs(F[steady])))


def test_static_fit_of_a_one_speed_record_gives_the_friction_level(record) -> None:
    res = fit_static(record)
    print(res.report())
    assert res.route == "plateaus" and res.model_name == "coulomb-viscous"
    sigma_2 = res["sigma_2"]
    assert sigma_2.value == 0.0 and sigma_2.fixed and not sigma_2.identifiable
    assert any("cannot be told apart" in w for w in res.summary.warnings)
    level = sliding_median(record)
    print(f"F_c {res['F_c'].value:.4f} N, measured median in steady sliding {level:.4f} N")
    assert abs(res["F_c"].value / level - 1) < 0.02
    assert res["F_c"].stderr is not None and res["F_c"].stderr < 0.01 * res["F_c"].value
    doc = res.to_dict()
    assert doc["model"] == "coulomb-viscous" and doc["parameters"]["sigma_2"]["identifiable"] is False
    assert set(doc["parameters"]) == {"F_c", "sigma_2"}


def test_gms_beats_lugre_and_the_static_map_on_held_out_half(record) -> None:
    """Fit on the first half of the loaded part, validate on the second."""
    mid = 0.5 * (record.time[0] + record.time[-1])
    first, second = record.window(record.time[0], mid), record.window(mid, record.time[-1])
    static = fit_static(first).model
    fit = fit_gms(measured_friction(first, 0.0), static, held_out=[("second half", measured_friction(second, 0.0))])
    print(fit.report())
    m = fit.model
    assert all(k > 0 for k in m.k) and all(w > 0 for w in m.W)
    assert abs(sum(m.W) / sliding_median(first) - 1) < 0.02
    table = {r.model: [v.nrmse for v in r.validations] for r in fit.comparison.rows}
    for j in (0, 1):  # fit half, held-out half
        assert table["gms"][j] < table["lugre"][j] < table["static"][j]
        assert table["gms"][j] <= table["dahl"][j] * 1.05
    # Measured: GMS 7.1 % / 9.5 % (fit / held-out), LuGre 16.6 % / 18.2 %, Dahl 7.2 % / 9.6 %.
    assert table["gms"][0] < 0.09 and table["gms"][1] < 0.12
    assert table["gms"][1] < 0.6 * table["lugre"][1]


def test_cli_fit_static_then_fit_gms_end_to_end(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    static_file = tmp_path / "fitting" / "tribometer_static.json"
    assert main(["fit-static", str(PATH), "--out", str(static_file)]) == 0
    out = capsys.readouterr().out
    assert "sigma_2" in out and "not identifiable" in out
    code = main(["fit-gms", str(PATH), "--static", str(static_file), "--out", "fitting/gms.json",
                 "--plot", "gms.png", "--quiet"])
    out = capsys.readouterr().out
    print(out)
    assert code == 0
    assert "mass 0 kg (none: the rig measures friction directly)" in out
    assert (tmp_path / "gms.png").stat().st_size > 10_000
    doc = json.loads((tmp_path / "fitting" / "gms.json").read_text())
    assert doc["model"] == "gms"
    k, W = doc["parameters"]["k"]["value"], doc["parameters"]["W"]["value"]
    assert all(v > 0 for v in k) and all(v > 0 for v in W)
    rows = {r["model"]: r["validation"][0]["nrmse"] for r in doc["fit"]["comparison"]["rows"]}
    assert set(rows) == {"gms", "lugre", "dahl", "static"}
    assert rows["gms"] < rows["lugre"] < rows["static"]


@pytest.fixture(scope="module")
def exact_map_fit(record):
    """The library's fit with the static map taken as exact (no static covariance), one element."""
    static = fit_static(record)
    fit = fit_gms(measured_friction(record, 0.0), static.model, elements=1, compare=False, max_workers=1)
    return fit, static


def test_the_plateau_and_the_presliding_range_come_from_the_masing_branches(exact_map_fit) -> None:
    """The loading from rest runs to about 240 um in u, the 99 Masing branches to about 114 um: the
    pooled curve beyond them is that one branch, which dips and rises again (it set a 'pre-sliding
    range' of 212 um, beyond every Masing branch, where the knot is at 60 um)."""
    fit, _ = exact_map_fit
    pooled = fit.pooled
    masing_ends = [e.u[-1] for e in pooled.estimates if not e.branch.from_rest]
    assert len(masing_ends) >= 90
    assert pooled.count.min() >= 2  # the grid is covered by several branches everywhere
    assert pooled.u_saturation < min(masing_ends)
    assert fit.knots.knots[0] < pooled.u_saturation < 2 * fit.knots.knots[0]
    # the plateau is the Masing branches' own: the median of their ends' level
    tails = [np.interp(0.9 * e.u[-1], e.u, e.force) for e in pooled.estimates if not e.branch.from_rest]
    assert abs(pooled.top / np.median(tails) - 1) < 0.01
    assert pooled.presliding_resolved and fit.to_dict()["virgin_curve"]["presliding_resolved"] is True
    assert f"pre-sliding range {pooled.u_saturation * 1e6:.3g} um" in fit.report()


def test_the_attraction_line_gives_the_c_that_the_model_keeps(exact_map_fit) -> None:
    """C is not identifiable here (the scan is flat): the line must give the kept 2000 N/s, not
    the minimum of a flat scan (it printed 3.162 N/s)."""
    fit, _ = exact_map_fit
    costs = [c for _, c in fit.attraction.grid]
    assert not fit.attraction.identifiable and max(costs) - min(costs) < 1e-6 * min(costs)
    assert fit.attraction.C == fit.knots_model.C == fit.model.C == 2000.0
    assert not fit.attraction.at_bound
    line = next(x for x in fit.report().splitlines() if x.startswith("attraction C"))
    assert line.endswith("kept at its start value 2000 N/s"), line
    assert fit.to_dict()["knots_stage"]["C"] == 2000.0


def test_values_the_constraints_hold_are_printed_held_not_plus_minus_zero(exact_map_fit) -> None:
    """One element, the map taken as exact: W_1 = sum W = F_s and alpha_1 = 1 are held, not known
    to +/- 0; with the static fit's covariance W_1 has the standard error of F_c."""
    from dataclasses import replace

    from ident.fitting.gms.result import static_covariance

    fit, static = exact_map_fit
    report = fit.report()
    assert "+/- 0 " not in report
    rows = {p.name: p for p in fit.parameters()}
    for name in ("W_1", "alpha_1"):
        assert rows[name].stderr is None and rows[name].fixed and rows[name].note.startswith("held: "), rows[name]
        assert f"{name:<11} = " in report and "(fixed)" in next(x for x in report.splitlines()
                                                                if x.startswith(f"{name:<11} ="))
    assert rows["k_1"].stderr is not None and rows["k_1"].stderr > 0
    doc = fit.model_document()
    assert doc["parameters"]["W"]["stderr"] == [None] and doc["parameters"]["alpha"]["stderr"] == [None]
    with_map = replace(fit, static_covariance=static_covariance(static.to_dict()))
    rows = {p.name: p for p in with_map.parameters()}
    assert rows["W_1"].stderr == pytest.approx(static["F_c"].stderr, rel=1e-6)
    assert rows["alpha_1"].stderr is None and rows["alpha_1"].note.startswith("held: ")
    assert "+/- 0 " not in with_map.report()


def test_an_estimated_delay_is_drawn_honestly_and_not_advised_again(record) -> None:
    """With delay='auto' the delay steps to the fixed point of two rounds, off the last round's
    scan: the star must sit on the scan it is drawn on, the estimate be labelled as off it, and
    the report not advise --delay auto again."""
    static = fit_static(record).model
    fit = fit_gms(measured_friction(record, 0.0), static, elements=1, delay="auto", compare=False, max_workers=1)
    d = fit.drive
    assert d.delay_setting == "auto" and d.scan_minimum is not None and d.scan_minimum != d.delay
    assert not any("try --delay auto" in w for w in fit.warnings)
    timing = [w for w in fit.warnings if w.startswith("the timing")]
    assert all("does not determine the delay" in w for w in timing)
    ax = d.plot().axes[0]
    scan_x, scan_y = ax.lines[0].get_data()
    star_x, star_y = ax.lines[1].get_data()
    assert star_y[0] == pytest.approx(np.interp(star_x[0], scan_x, scan_y), rel=0.01)  # on the scan
    assert star_x[0] == pytest.approx(d.scan_minimum / d.sample_time)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[0].startswith("scan of the last round") and "off this scan" in labels[-1]
    assert fit.to_dict()["drive"]["scan_minimum"] == d.scan_minimum
