"""``ident predict`` and :func:`ident.validation.predict.predict`: a model's force along a record."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ident.cli import main
from ident.data import load_emps, load_tribometer
from ident.data.dataset import Columns
from ident.errors import InputError
from ident.modelfile import model_to_dict, read_model, write_model
from ident.models import GMS, CoulombViscous, Dahl, PeriodicForce, PositionDependent, Stribeck
from ident.validation.predict import COLUMNS, load_prediction_record, predict

COGGING = PeriodicForce(0.012, (1, 2), (1.5, 0.5), (0.4, 2.0))


def sine_record(n: int = 3001, dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) * dt
    return t, 0.01 + 0.004 * np.sin(2 * np.pi * 0.5 * t)


def test_total_is_the_friction_plus_the_position_force_at_the_record_position():
    t, x = sine_record()
    model = PositionDependent(GMS(), COGGING)
    p = predict(model, Columns(values={"time": t, "position": x}))
    assert p.velocity_source == "position differences" and p.measured_name is None and p.nrmse is None
    assert np.array_equal(p.position_force, COGGING.force(x))
    assert np.array_equal(p.total, p.friction + p.position_force)
    # Each sample advances the model over the interval that ends there: the driven displacement.
    assert np.allclose(p.friction[1:], GMS().simulate_displacement(t, x).force[1:], rtol=0, atol=1e-12)
    assert list(p.columns()) == list(COLUMNS)


def test_velocity_column_is_used_and_the_error_names_its_column():
    t, x = sine_record()
    v = np.gradient(x, t)
    truth = Stribeck().force(v) + COGGING.force(x)
    model = PositionDependent(Stribeck(), COGGING)
    p = predict(model, Columns(values={"time": t, "position": x, "velocity": v, "friction": truth}))
    assert p.velocity_source == "velocity column" and p.measured_name == "friction"
    assert p.nrmse < 1e-9 and p.nrmse_friction > 0.01
    force = predict(model, Columns(values={"time": t, "position": x, "velocity": v, "force": truth + 0.5}))
    assert force.measured_name == "force" and 0.0 < force.nrmse < 0.1 and force.nrmse_friction is None
    assert "'force' column" in force.report()
    assert force.to_dict()["compared_with"] == "force"


def test_first_sample_sets_the_model_in_motion():
    t = np.arange(100) * 1e-3
    p = predict(Stribeck(), Columns(values={"time": t, "position": 0.02 * t}))
    assert np.allclose(p.friction, Stribeck().force(0.02), rtol=1e-12)


def write_csv(path, columns: dict[str, np.ndarray]) -> None:
    rows = np.column_stack(list(columns.values())).tolist()
    path.write_text(",".join(columns) + "\n" + "\n".join(",".join(map(repr, r)) for r in rows) + "\n")


def test_cli_writes_the_columns_and_prints_the_nrmse(tmp_path, capsys):
    t, x = sine_record()
    model = PositionDependent(Stribeck(), COGGING)
    alone = predict(model, Columns(values={"time": t, "position": x}))
    truth = alone.total
    # the record's friction column as a generated record holds it: the friction without g(x)
    write_csv(tmp_path / "rec.csv", {"time": t, "position": x, "friction": alone.friction})
    write_model(tmp_path / "m.json", model_to_dict(model, plant={"mass": 20.0}))
    out, png = tmp_path / "pred.csv", tmp_path / "pred.png"
    assert main(["predict", str(tmp_path / "m.json"), str(tmp_path / "rec.csv"), "--out", str(out),
                 "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "NRMSE of the friction part against the record's 'friction' column: 0.000 %" in text
    lines = out.read_text().splitlines()
    assert lines[1] == ",".join(COLUMNS)
    table = np.loadtxt(out, delimiter=",", skiprows=2)
    assert table.shape == (len(t), 6) and np.array_equal(table[:, 5], truth)
    assert png.stat().st_size > 1000
    # the figure says what the error is measured against, as the report does
    fig = predict(model, Columns(values={"time": t, "position": x, "force": truth})).plot()
    assert fig.axes[0].get_title().endswith("NRMSE of the total against the record's force 0 % (the inertial force "
                                            "included)")


def test_cli_refuses_a_record_without_position_and_writes_nothing(tmp_path, capsys):
    t = np.arange(50) * 1e-3
    write_csv(tmp_path / "v.csv", {"time": t, "velocity": np.full(50, 0.01)})
    write_model(tmp_path / "m.json", model_to_dict(GMS()))
    out = tmp_path / "pred.csv"
    assert main(["predict", str(tmp_path / "m.json"), str(tmp_path / "v.csv"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'position'" in err[0] and not out.exists()
    with pytest.raises(InputError, match="position"):
        load_prediction_record(tmp_path / "v.csv")
    plant = tmp_path / "plant.json"
    plant.write_text(json.dumps(model_to_dict(None, plant={"mass": 20.0, "damping": 0.0})))
    write_csv(tmp_path / "x.csv", {"time": t, "position": 0.01 * t})
    assert main(["predict", str(plant), str(tmp_path / "x.csv")]) == 2
    assert "no friction model" in capsys.readouterr().err


DATA = Path(__file__).resolve().parents[1] / "data"
TRIBOMETER = DATA / "tribometer" / "test_data_2.txt"
EMPS = DATA / "emps" / "DATA_EMPS.mat"


@pytest.mark.skipif(not TRIBOMETER.exists(), reason="tribometer record not shipped")
def test_cli_reads_the_tribometer_record_as_the_fits_do(tmp_path, capsys):
    """The friction with the sign of the velocity and the loaded part only, as load_tribometer gives them."""
    model = Dahl(sigma_0=4e4, delta_d=1.0, static=CoulombViscous(F_c=2.3, sigma_2=0.0))
    write_model(tmp_path / "m.json", model_to_dict(model))
    out = tmp_path / "pred.csv"
    assert main(["predict", str(tmp_path / "m.json"), str(TRIBOMETER), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    record = load_tribometer(TRIBOMETER)
    library = predict(read_model(tmp_path / "m.json").model, record)
    assert f"NRMSE of the total against the record's 'friction' column: {100 * library.nrmse:.3f} %" in text
    table = np.loadtxt(out, delimiter=",", skiprows=2)
    assert np.array_equal(table[:, 0], record.time) and np.array_equal(table[:, 5], library.total)
    # The file's own sign is opposite to the velocity: read as it is, the prediction is in antiphase with it.
    raw = Columns(values={"time": record.time, "position": record.position, "friction": -record.friction})
    assert library.nrmse < 0.5 < 1.5 < predict(model, raw).nrmse
    assert load_prediction_record(TRIBOMETER).meta["format"] == "tribometer"
    # A measured friction column is not called a generated record's true friction.
    assert "generated record" not in text


def test_a_generated_records_friction_column_is_named_the_true_friction(tmp_path, capsys):
    # The shipped held-out record (ident generate's header): the error against its noise-free friction
    # column is told apart from fit-gms's, against the measured F - m a.
    root = Path(__file__).resolve().parents[1]
    assert main(["predict", str(root / "fitting/gms.json"), str(root / "data/presliding_heldout.csv"),
                 "--out", str(tmp_path / "p.csv")]) == 0
    assert "(a generated record: its friction column is the true friction, without noise; the fits compare" \
        in capsys.readouterr().out


@pytest.mark.skipif(not EMPS.exists(), reason="EMPS data not shipped")
def test_cli_reads_the_emps_record_without_a_mapping(tmp_path, capsys):
    write_model(tmp_path / "m.json", model_to_dict(CoulombViscous(F_c=20.0, sigma_2=200.0)))
    mapped = ["--column", "time=t", "--column", "position=qm", "--column", "force=vir", "--force-gain", "35.15065188"]
    outputs = []
    for options in ([], mapped):
        out = tmp_path / f"pred{len(outputs)}.csv"
        assert main(["predict", str(tmp_path / "m.json"), str(EMPS), "--out", str(out), *options]) == 0
        outputs.append((capsys.readouterr().out, out.read_text().splitlines()[1:]))
    assert outputs[0][1] == outputs[1][1]
    library = predict(read_model(tmp_path / "m.json").model, load_emps(EMPS))
    assert f"'force' column: {100 * library.nrmse:.3f} %" in outputs[0][0]
    assert main(["predict", str(tmp_path / "m.json"), str(EMPS), "--rotary"]) == 2
    assert "a record of a linear axis (the EMPS record" in capsys.readouterr().err


def test_with_a_position_force_the_like_for_like_error_leads_report_figure_and_summary():
    """A record's friction column without g(x) (as a generated record holds it, docs/data.md): the friction
    part's NRMSE comes first in the report, in the figure's title and in the summary; the total's, which
    then measures g(x), after it and said as what it is."""
    t, x = sine_record()
    model = PositionDependent(GMS(), COGGING)
    rng = np.random.default_rng(1)
    friction = predict(GMS(), Columns(values={"time": t, "position": x})).friction + 0.05 * rng.standard_normal(len(t))
    p = predict(model, Columns(values={"time": t, "position": x, "friction": friction}))
    assert 0.0 < p.nrmse_friction < 0.01 < 0.05 < p.nrmse  # g(x) is the total's error
    assert (p.compared, p.nrmse_compared) == ("friction", p.nrmse_friction)
    lines = [line for line in p.report().splitlines() if "NRMSE" in line]
    assert lines == [f"  NRMSE of the friction part against the record's 'friction' column: "
                     f"{100 * p.nrmse_friction:.3f} %",
                     f"  NRMSE of the total (friction + g(x)) against it: {100 * p.nrmse:.3f} %"]
    assert "measures g(x)" in p.report().split(lines[1])[1]
    title = p.plot().axes[0].get_title()
    assert title.startswith(f"gms + periodic position force: NRMSE of the friction part against the record's "
                            f"friction {100 * p.nrmse_friction:.4g} % ")
    assert title.endswith(f"(the total with g(x): {100 * p.nrmse:.4g} %)")
    summary = p.to_dict()
    assert list(summary)[list(summary).index("compared_with"):][:3] == ["compared_with", "compared", "nrmse_compared"]
    assert summary["nrmse_compared"] == p.nrmse_friction and summary["nrmse"] == p.nrmse
    # a force column is compared with the total (it holds g(x), and mass a); without g the total is the friction
    force = predict(model, Columns(values={"time": t, "position": x, "force": friction + COGGING.force(x)}))
    assert (force.compared, force.nrmse_compared) == ("total", force.nrmse)
    plain = predict(GMS(), Columns(values={"time": t, "position": x, "friction": friction}))
    assert plain.compared == "friction" and plain.nrmse_compared == plain.nrmse_friction == plain.nrmse
    assert sum("NRMSE" in line for line in plain.report().splitlines()) == 1
