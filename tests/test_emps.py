"""EMPS benchmark (real data): IDIM-LS estimates against the published values.

Janot, Gautier, Brunot, "Data Set and Reference Models of EMPS", Workshop on Nonlinear
System Identification Benchmarks, 2019 (data/emps/SOURCE.md). The published IDIM-LS
estimates come from the benchmark's script: Butterworth order 4 at 100 Hz (5 x the 20 Hz
position-loop bandwidth) run with filtfilt, central differences, 50 border samples,
decimation by 10 (Chebyshev order 8, zero phase), least squares on [qdd, qd, sign(qd), 1].
``ident fit-static`` with its defaults (cut-off fs/10, decimation round(fs / cut-off),
border 5 fs / cut-off) is that recipe.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

from ident.cli import main
from ident.modelfile import read_model

GAIN = "35.15065188"
COLUMNS = ["--column", "time=t", "--column", "position=qm", "--column", "force=vir", "--force-gain", GAIN]
PUBLISHED = {"mass": 95.1089, "sigma_2": 203.5034, "F_c": 20.3935, "offset": -3.1648}
PUBLISHED_ASYMMETRIC = {"mass": 95.1540, "sigma_2_pos": 166.7061, "F_c_pos": 20.1440,
                        "sigma_2_neg": 240.4236, "F_c_neg": 20.6277}
PUBLISHED_RELATIVE_ERROR = 4.0834  # % on the estimation record
PUBLISHED_CROSS_VALIDATION = 5.9824  # % on DATA_EMPS_PULSES.mat


def _emps_dir() -> Path | None:
    candidates = [os.environ.get("IDENT_EMPS_DIR"), Path(__file__).resolve().parents[1] / "data" / "emps"]
    for c in candidates:
        if c and (Path(c) / "DATA_EMPS.mat").exists() and (Path(c) / "DATA_EMPS_PULSES.mat").exists():
            return Path(c)
    return None


EMPS = _emps_dir()
pytestmark = pytest.mark.skipif(EMPS is None, reason="EMPS data not found (data/emps or IDENT_EMPS_DIR)")


def _fit(tmp_path, capsys, *options):
    out = tmp_path / "static.json"
    code = main(["fit-static", str(EMPS / "DATA_EMPS.mat"), *COLUMNS, "--model", "coulomb-viscous",
                 "--estimate-mass", *options, "--out", str(out),
                 "--validate-on", str(EMPS / "DATA_EMPS_PULSES.mat")])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return read_model(out), captured.out


def test_emps_idim_ls_matches_published_estimates(tmp_path, capsys):
    mf, report = _fit(tmp_path, capsys, "--offset")
    values = mf.values
    for name in ("mass", "sigma_2", "F_c"):
        assert values[name] == pytest.approx(PUBLISHED[name], rel=0.01), name
    assert abs(values["offset"] - PUBLISHED["offset"]) < 0.1
    # relative standard deviations of the paper: M 0.11 %, Fv 0.56 %, Fc 0.50 %, the IDIM-LS ones, kept in
    # the model file beside the standard errors, which the block jackknife widens (correlated residuals)
    idim_ls = mf.fit["processing"]["idim_ls_stderr"]
    for name, rel in (("mass", 0.0011), ("sigma_2", 0.0056), ("F_c", 0.0050)):
        assert idim_ls[name] / values[name] == pytest.approx(rel, rel=0.25), name
    assert "4.0" in report  # relative force error of the fit, published 4.08 %
    validation = mf.fit["validation"]["relative_error_pct"]
    assert validation == pytest.approx(PUBLISHED_CROSS_VALIDATION, abs=0.1)


def test_emps_direction_dependent_friction_matches_published(tmp_path, capsys):
    mf, _ = _fit(tmp_path, capsys, "--asymmetric")
    for name, value in PUBLISHED_ASYMMETRIC.items():
        assert mf.values[name] == pytest.approx(value, rel=0.01), name
    assert mf.fit["validation"]["relative_error_pct"] < PUBLISHED_CROSS_VALIDATION


def test_emps_stribeck_is_reported_without_inventing_static_friction(tmp_path, capsys):
    """The axis never stays long at low speed: F_s, v_s, delta must not come out as firm numbers."""
    out = tmp_path / "stribeck.json"
    code = main(["fit-static", str(EMPS / "DATA_EMPS.mat"), *COLUMNS, "--estimate-mass", "--offset",
                 "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    mf = read_model(out)
    assert mf.values["mass"] == pytest.approx(PUBLISHED["mass"], rel=0.01)
    for name in ("F_s", "v_s", "delta"):
        entry = mf.document["parameters"][name]
        assert entry["stderr"] is None and entry["identifiable"] is False, name
    assert "not identifiable" in captured.out and "coulomb-viscous" in captured.out
    rows = {row["model"]: row for row in mf.fit["comparison"]}
    assert set(rows) == {"stribeck", "coulomb-viscous"}


def test_fit_gms_warns_that_the_record_holds_no_presliding(tmp_path, capsys):
    """Strokes of gross sliding only (data/README.md: no pre-sliding data): the pooled virgin curve
    is already at about two thirds of its plateau at its first grid point. The fit runs (its GMS
    describes the reversals' transients) but must say so, not give a 'pre-sliding range' of 44 mm."""
    _fit(tmp_path, capsys, "--offset")
    out = tmp_path / "gms.json"
    code = main(["fit-gms", str(EMPS / "DATA_EMPS.mat"), "--static", str(tmp_path / "static.json"),
                 "--out", str(out), "--elements", "1", "--no-compare", "--quiet"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    line = next(x for x in captured.out.splitlines() if x.startswith("virgin curve:"))
    assert "pre-sliding not resolved" in line and "pre-sliding range" not in line, line
    assert "warning: no pre-sliding in the record" in captured.out
    fit = read_model(out).fit
    assert fit["virgin_curve"]["presliding_resolved"] is False and fit["virgin_curve"]["first_level"] >= 0.5
    assert any(w.startswith("no pre-sliding in the record") for w in fit["warnings"])


def test_the_drive_command_mapped_as_force_without_its_gain_is_refused(tmp_path, capsys):
    # force=vir without --force-gain would take volts for newtons (a mass of 2.7 kg): refused in one line
    # that names the file's gain, before any fit, and nothing is written.
    out = tmp_path / "static.json"
    code = main(["fit-static", str(EMPS / "DATA_EMPS.mat"), *COLUMNS[:6], "--model", "coulomb-viscous",
                 "--estimate-mass", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and not out.exists()
    assert "is the EMPS drive's command in V" in err and f"--force-gain {GAIN}" in err


def test_the_two_records_agree_within_the_standard_errors(tmp_path, capsys):
    # The estimation and the pulses records of one machine: their Coulomb-viscous fits agree within the
    # standard errors (the IDIM-LS ones widened by the block jackknife: the decimated residuals are
    # correlated), where the IDIM-LS errors alone put sigma_2 3.4 and F_c 2.6 of theirs apart.
    fits = {}
    for record in ("DATA_EMPS", "DATA_EMPS_PULSES"):
        out = tmp_path / f"{record}.json"
        assert main(["fit-static", str(EMPS / f"{record}.mat"), *COLUMNS, "--model", "coulomb-viscous",
                     "--estimate-mass", "--offset", "--out", str(out)]) == 0
        fits[record] = read_model(out)
    capsys.readouterr()
    a, b = fits["DATA_EMPS"], fits["DATA_EMPS_PULSES"]
    for name in ("F_c", "sigma_2", "offset"):
        apart = abs(a.values[name] - b.values[name]) / math.hypot(a.stderr[name], b.stderr[name])
        naive = abs(a.values[name] - b.values[name]) / math.hypot(
            *(f.fit["processing"]["idim_ls_stderr"][name] for f in (a, b)))
        assert apart < 1.5, (name, apart)
        assert naive > 2.5 or name == "offset", (name, naive)  # what the IDIM-LS errors alone say
