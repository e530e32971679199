"""Loading and writing records: contract CSV, MAT (EMPS), the tribometer file, and every bad input."""

from __future__ import annotations

import hashlib
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from scipy.io import loadmat, savemat

from ident.data import (
    MIN_SAMPLES,
    Dataset,
    DataWarning,
    load_columns,
    load_emps,
    load_record,
    load_tribometer,
    unit_factor,
    write_csv,
)
from ident.errors import InputError

DATA = Path(__file__).resolve().parents[1] / "data"
EMPS = DATA / "emps" / "DATA_EMPS.mat"
EMPS_PULSES = DATA / "emps" / "DATA_EMPS_PULSES.mat"
TRIBOMETER = DATA / "tribometer" / "test_data_2.txt"
EMPS_COLUMNS = {"time": "t", "position": "qm", "force": "vir", "reference": "qg"}
EMPS_GAIN = 35.15065188


def digest(path: Path) -> str:
    with open(path, "rb") as handle:
        return hashlib.sha256(handle.read()).hexdigest()


def table(header: str, rows: list[str]) -> str:
    return header + "\n" + "\n".join(rows) + "\n"


def good_rows(n: int = 30, sep: str = ",") -> list[str]:
    return [sep.join(repr(float(v)) for v in (0.001 * i, 1e-4 * np.sin(0.3 * i), 5.0 + i)) for i in range(n)]


@pytest.fixture
def good_csv(tmp_path: Path) -> Path:
    path = tmp_path / "good.csv"
    path.write_text(table("time,position,force", good_rows()))
    return path


def write(tmp_path: Path, text: str, name: str = "bad.csv") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def error_of(path: Path, **kwargs) -> str:
    """The message of the InputError that loading ``path`` raises; it must be one line naming the file."""
    before = digest(path) if path.is_file() else None
    with pytest.raises(InputError) as info:
        load_record(path, **kwargs)
    message = str(info.value)
    assert "\n" not in message
    assert path.name in message
    if before is not None:
        assert digest(path) == before
    return message


# --------------------------------------------------------------------------- good CSV


def test_contract_csv_loads(good_csv: Path) -> None:
    d = load_record(good_csv)
    assert d.n_samples == 30
    assert d.source == str(good_csv)
    assert d.time[1] == 0.001 and d.force[2] == 7.0
    assert d.velocity is None and d.reference is None and d.friction is None
    assert d.meta["format"] == "csv"
    assert d.meta["columns"] == {"time": "time", "position": "position", "force": "force"}
    assert d.meta["units"] == {"time": "s", "position": "m", "force": "N"}


def test_comments_blank_lines_tabs_semicolons_and_quotes(tmp_path: Path) -> None:
    rows = good_rows()
    base = load_record(write(tmp_path, table("time,position,force", rows), "base.csv"))
    text = "# first\n#second\n\n" + table('"time","position","force"', rows[:10] + ["", "# inside"] + rows[10:])
    commented = load_record(write(tmp_path, text, "commented.csv"))
    assert commented.meta["comments"] == ["first", "second", "inside"]
    tabbed = load_record(write(tmp_path, table("time\tposition\tforce", [r.replace(",", "\t") for r in rows]), "t.txt"))
    semi = load_record(write(tmp_path, table("time;position;force", [r.replace(",", ";") for r in rows]), "s.csv"))
    for other in (commented, tabbed, semi):
        np.testing.assert_array_equal(other.position, base.position)
        np.testing.assert_array_equal(other.time, base.time)


def test_header_names_are_case_insensitive_and_units_in_headers_are_honoured(tmp_path: Path) -> None:
    rows = [f"{i},{0.1 * i},{1000.0 + i}" for i in range(30)]
    d = load_record(write(tmp_path, table("Time [ms],Position [mm],Force [mN]", rows)))
    assert d.time[3] == pytest.approx(3e-3, rel=1e-15)
    assert d.position[2] == pytest.approx(2e-4, rel=1e-15)
    assert d.force[0] == pytest.approx(1.0, rel=1e-15)
    assert d.meta["units"] == {"time": "ms", "position": "mm", "force": "mN"}
    assert d.meta["conversion"]["position"]["unit_from"] == "header"


def test_measured_velocity_is_kept_and_optional_columns_load(tmp_path: Path) -> None:
    t = np.arange(40) * 1e-3
    x = 0.01 * np.sin(2 * np.pi * t)
    v = 0.02 * np.pi * np.cos(2 * np.pi * t)
    rows = [",".join(repr(float(v)) for v in r) for r in zip(t, x, 3 * t, v, x, 0.5 * t)]
    d = load_record(write(tmp_path, table("time,position,force,velocity,reference,friction", rows)))
    np.testing.assert_array_equal(d.velocity, v)
    np.testing.assert_array_equal(d.velocity_estimate(), v)
    np.testing.assert_array_equal(d.reference, x)
    np.testing.assert_array_equal(d.friction, 0.5 * t)
    assert d.meta["warnings"] == []


def test_velocity_far_from_the_derivative_of_position_is_warned(tmp_path: Path) -> None:
    t = np.arange(200) * 1e-3
    x = 0.01 * np.sin(2 * np.pi * t)
    v = 0.02 * np.pi * np.cos(2 * np.pi * t)
    rows = [",".join(repr(float(v)) for v in r) for r in zip(t, x, 3 * t, 100 * v)]  # velocity 100x too large
    d = load_record(write(tmp_path, table("time,position,force,velocity", rows)))
    assert any("velocity" in w and "units" in w for w in d.meta["warnings"])


def test_mapping_with_units_equals_si(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    n = 50
    t = np.cumsum(rng.uniform(1e-4, 1e-3, n))
    x = rng.uniform(-0.2, 0.2, n)
    f = rng.uniform(-30.0, 30.0, n)
    fr = rng.uniform(-5.0, 5.0, n)
    v = rng.uniform(-0.1, 0.1, n)
    si = write_csv(Dataset(time=t, position=x, force=f, friction=fr, velocity=v), tmp_path / "si.csv")
    rows = [",".join(repr(float(v)) for v in r) for r in zip(t * 1e3, x * 1e3, f * 1e6, fr * 1e6, v * 1e3)]
    scaled = write(tmp_path, table("zeit,x,u,ff,vel", rows), "scaled.csv")
    mapping = {"time": "zeit:ms", "position": "x:mm", "force": "u:uN", "friction": "ff:uN", "velocity": "vel:mm/s"}
    a, b = load_record(si), load_record(scaled, columns=mapping)
    for key in ("time", "position", "force", "friction", "velocity"):
        np.testing.assert_allclose(getattr(b, key), getattr(a, key), rtol=1e-15, atol=0)
    assert b.meta["units"] == {"time": "ms", "position": "mm", "force": "uN", "velocity": "mm/s", "friction": "uN"}
    assert b.meta["columns"]["position"] == "x"
    # the same through units written in the headers
    headed = write(tmp_path, table("time [ms],position [mm],force [uN],friction [uN],velocity [mm/s]", rows), "h.csv")
    c = load_record(headed)
    for key in ("time", "position", "force", "friction", "velocity"):
        np.testing.assert_array_equal(getattr(c, key), getattr(b, key))


def test_mapping_a_header_with_its_unit_and_force_gain(tmp_path: Path) -> None:
    rows = [f"{0.001 * i},{-110 + 0.001 * i},{0.5}" for i in range(30)]
    path = write(tmp_path, table("t [s],Position [mm],cmd [V]", rows))
    d = load_record(path, columns={"time": "t [s]", "position": "Position [mm]:mm", "force": "cmd"}, force_gain=4.0)
    assert d.position[0] == pytest.approx(-0.11, rel=1e-15)
    assert np.all(d.force == 2.0)
    assert d.meta["force_gain"] == 4.0 and d.meta["units"]["force"] == "V"


def test_mapping_unit_overriding_the_header_unit_is_warned(tmp_path: Path) -> None:
    rows = [f"{0.001 * i},{0.1 * i},1.0" for i in range(30)]
    d = load_record(write(tmp_path, table("time,x [mm],force", rows)), columns={"position": "x:um"})
    assert d.position[1] == pytest.approx(1e-7, rel=1e-15)
    assert any("overrides" in w for w in d.meta["warnings"])


def test_unit_factor() -> None:
    assert unit_factor("um", "position") == 1e-6
    assert unit_factor("mm/min", "velocity") == pytest.approx(1e-3 / 60)
    with pytest.raises(InputError, match="'mm' is a length unit, expected a force unit"):
        unit_factor("mm", "force")
    with pytest.raises(InputError, match="unknown column"):
        unit_factor("m", "speed")


# --------------------------------------------------------------------------- round trip


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@st.composite
def datasets(draw: st.DrawFn) -> Dataset:
    n = draw(st.integers(MIN_SAMPLES, 60))
    t0 = draw(st.floats(-1e3, 1e3))
    steps = draw(st.lists(st.floats(1e-6, 10.0), min_size=n - 1, max_size=n - 1))
    t = t0 + np.concatenate([[0.0], np.cumsum(steps)])
    position = np.array(draw(st.lists(st.floats(-2.0, 2.0), min_size=n, max_size=n)))
    position[0], position[-1] = -2.5e-3, 1.25e-7  # never constant
    force = np.array(draw(st.lists(st.floats(-1e12, 1e12), min_size=n, max_size=n)))
    optional = {}
    for name, values in (("velocity", st.floats(-10.0, 10.0)), ("reference", st.floats(-2.0, 2.0)),
                         ("friction", finite)):
        if draw(st.booleans()):
            optional[name] = np.array(draw(st.lists(values, min_size=n, max_size=n)))
    return Dataset(time=t, position=position, force=force, **optional)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=datasets(), comments=st.lists(st.text(st.characters(blacklist_categories=("Cs", "Cc"))), max_size=3))
@example(data=Dataset(time=np.arange(20.0), position=np.r_[-0.0, 5e-324, np.linspace(-1, 1, 18)],
                      force=np.full(20, 0.1), friction=np.full(20, 1e300)),
         comments=["  indented", "", "#", "two\nlines  "])
def test_csv_round_trip_is_exact(data: Dataset, comments: list[str]) -> None:
    if np.any(np.diff(data.time) <= 0):
        return  # t0 + cumsum may round two times together; not a dataset
    with tempfile.TemporaryDirectory() as folder:
        path = write_csv(data, Path(folder) / "round.csv", comments=comments)
        back = load_record(path)
        assert sorted(p.name for p in Path(folder).iterdir()) == ["round.csv"]  # no temporary left
    assert set(back.columns()) == set(data.columns())
    for name, values in data.columns().items():
        assert np.array_equal(getattr(back, name), values), name
        assert np.array_equal(np.signbit(getattr(back, name)), np.signbit(values)), name  # -0.0 too
    assert back.meta["comments"] == [line.rstrip() for c in comments for line in (c.splitlines() or [""])]


def test_write_csv_layout_and_no_nan_dataset(tmp_path: Path) -> None:
    t = np.arange(25) * 0.1
    d = Dataset(time=t, position=t / 3, force=np.ones(25), friction=np.zeros(25))
    out = write_csv(d, tmp_path / "sub" / "d.csv", comments=["two\nlines"])
    lines = out.read_text().splitlines()
    assert lines[:3] == ["# two", "# lines", "time,position,force,friction"]
    assert lines[4].split(",")[1] == repr(0.1 / 3)
    # A dataset cannot hold a NaN (it is refused when made), so no file can get one.
    with pytest.raises(InputError, match=r"index 11 \(sample 12\), column 'position' is NaN"):
        Dataset(time=t, position=np.where(t > 1, np.nan, t), force=np.ones(25))


# --------------------------------------------------------------------------- shipped data


def test_emps_loads_with_mapping_and_gain() -> None:
    before = digest(EMPS)
    d = load_record(EMPS, columns=EMPS_COLUMNS, force_gain=EMPS_GAIN)
    assert digest(EMPS) == before
    raw = loadmat(EMPS)
    assert d.n_samples == 24841
    assert np.array_equal(d.force, EMPS_GAIN * raw["vir"].ravel())
    assert np.array_equal(d.position, raw["qm"].ravel())
    assert np.array_equal(d.reference, raw["qg"].ravel())
    assert Path(d.source).name == "DATA_EMPS.mat" and d.meta["format"] == "mat"
    assert d.meta["columns"] == EMPS_COLUMNS and d.meta["force_gain"] == EMPS_GAIN
    assert d.duration == pytest.approx(24.84, abs=1e-3)
    assert 0.2 < np.ptp(d.position) < 0.3  # metres: the axis travels about 0.25 m


def test_emps_loader_uses_the_gain_stored_in_the_file() -> None:
    d = load_emps(EMPS)
    raw = loadmat(EMPS)
    assert d.meta["force_gain_from"] == "gtau in the file"
    np.testing.assert_allclose(d.force, EMPS_GAIN * raw["vir"].ravel(), rtol=1e-10)
    assert d.meta["emps"]["kp"] == 160.18
    auto = load_record(EMPS)  # recognised by its variables
    assert np.array_equal(auto.force, d.force)
    pulses = load_emps(EMPS_PULSES)
    assert pulses.n_samples == 24841 and "pulses_N" in pulses.meta["ignored_columns"]


def test_tribometer_loads_in_si() -> None:
    before = digest(TRIBOMETER)
    full = load_tribometer(TRIBOMETER, loaded_only=False)
    d = load_tribometer(TRIBOMETER)
    assert digest(TRIBOMETER) == before
    assert full.n_samples == 42579 and full.time[-1] == pytest.approx(213.784)
    # position: an absolute reading near -0.11 m, stroke 0.24 mm
    assert np.all((d.position > -0.1101) & (d.position < -0.1097))
    assert np.ptp(d.position) == pytest.approx(2.397e-4, rel=1e-3)
    # friction: about 2.3 N at a 5 N normal load (friction coefficient about 0.46)
    assert 2.0 < np.median(np.abs(d.friction)) < 2.6 and np.max(np.abs(d.friction)) < 3.0
    assert np.array_equal(d.force, d.friction)
    assert d.meta["normal_load"]["plateau"] == pytest.approx(5.0, abs=0.01)
    assert d.meta["normal_load"]["min"] > 0.99 * d.meta["normal_load"]["plateau"]
    t0, t1 = d.meta["loaded_window"]
    assert 7.7 < t0 < 7.8 and 209.7 < t1 < 209.9
    assert d.meta["units"] == {"time": "s", "normal": "uN", "position": "mm", "friction": "uN"}
    assert "flipped" in d.meta["sign"] and Path(d.source).name == "test_data_2.txt"
    via_record = load_record(TRIBOMETER)
    assert via_record.meta["format"] == "tribometer" and np.array_equal(via_record.friction, d.friction)


def test_tribometer_friction_sign_follows_velocity() -> None:
    """The file's friction opposes the velocity; the loader flips it to the contract convention."""
    raw = np.loadtxt(TRIBOMETER, delimiter="\t", skiprows=1)
    t, normal, x, f = raw[:, 0], raw[:, 1] * 1e-6, raw[:, 2] * 1e-3, raw[:, 3] * 1e-6
    v = np.gradient(x, t)
    loaded = normal > 4.9
    # each stroke: the samples sliding at > 0.1 mm/s, in one direction, under load
    sliding = np.flatnonzero(loaded & (np.abs(v) > 1e-4))
    strokes = [s for s in np.split(sliding, np.flatnonzero(np.diff(sliding) > 1) + 1) if s.size > 20]
    assert len(strokes) > 90
    for stroke in strokes:
        tail = stroke[-stroke.size // 4:]  # gross sliding, past the pre-sliding transition
        assert np.sign(np.mean(f[tail])) == -np.sign(np.mean(v[tail]))  # raw file: opposite sign
    agree_raw = np.mean(np.sign(f[sliding]) == np.sign(v[sliding]))
    assert agree_raw < 0.3
    # the loaded dataset: friction has the sign of the position derivative
    d = load_tribometer(TRIBOMETER)
    dv = np.gradient(d.position, d.time)
    moving = np.abs(dv) > 1e-4
    assert np.mean(np.sign(d.friction[moving]) == np.sign(dv[moving])) > 0.7
    assert np.corrcoef(d.friction[moving], dv[moving])[0, 1] > 0.5
    keep = (t >= d.time[0]) & (t <= d.time[-1])
    assert np.array_equal(d.friction, -(raw[keep, 3] / 1e6))


def test_tribometer_options(tmp_path: Path) -> None:
    assert load_tribometer(TRIBOMETER, load_fraction=0.2).n_samples > load_tribometer(TRIBOMETER).n_samples
    for bad in (0.0, 1.5, float("nan")):
        with pytest.raises(InputError, match="load_fraction"):
            load_tribometer(TRIBOMETER, load_fraction=bad)
    with pytest.raises(InputError, match="force gain does not apply"):
        load_record(TRIBOMETER, force_gain=2.0)
    other = write(tmp_path, table("time,position,force", good_rows()))
    with pytest.raises(InputError, match=r"not the tribometer layout; headers found: 'time', 'position', 'force'"):
        load_tribometer(other)


# --------------------------------------------------------------------------- bad files


def test_missing_file_and_directory(tmp_path: Path) -> None:
    assert "file not found" in error_of(tmp_path / "nope.csv")
    assert "is a directory" in error_of(tmp_path)


def test_unreadable_file(tmp_path: Path, good_csv: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(self: Path, *args: object, **kwargs: object) -> bytes:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(Path, "open", refuse)
    assert "permission denied" in error_of(good_csv)


def test_empty_and_header_only_files(tmp_path: Path) -> None:
    assert "is empty" in error_of(write(tmp_path, ""))
    assert "is empty" in error_of(write(tmp_path, "\n  \n"))
    assert "only comment lines" in error_of(write(tmp_path, "# nothing\n"))
    assert "no data rows" in error_of(write(tmp_path, "time,position,force\n"))


def test_not_text_and_not_mat(tmp_path: Path) -> None:
    binary = tmp_path / "record.bin"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(256)))
    assert "neither a text table (CSV) nor a MATLAB .mat file" in error_of(binary)
    fake = tmp_path / "fake.mat"
    fake.write_bytes(b"this is not a mat file at all, just text pretending" * 4)
    assert "not a readable MATLAB .mat file" in error_of(fake)
    hdf = tmp_path / "new.mat"
    hdf.write_bytes(b"MATLAB 7.3 MAT-file, Platform: GLNXA64" + b" " * 200)
    assert "v7.3" in error_of(hdf)


def test_missing_column_lists_headers_and_suggests_column(tmp_path: Path) -> None:
    msg = error_of(write(tmp_path, table("time,x,force", good_rows())))
    assert "no column for 'position' [m]" in msg
    assert "headers found: 'time', 'x', 'force'" in msg
    assert "--column position=x" in msg
    misnamed = error_of(write(tmp_path, table("time,postion,force", good_rows()), "misnamed.csv"))
    assert "--column position=postion" in misnamed


def test_mapped_header_that_does_not_exist(tmp_path: Path, good_csv: Path) -> None:
    msg = error_of(good_csv, columns={"position": "pos"})
    assert "mapped header 'pos' (for position) does not exist" in msg
    assert "headers found: 'time', 'position', 'force'" in msg
    assert "did you mean 'position'" in error_of(good_csv, columns={"position": "Position"})
    with pytest.raises(InputError, match=r"unknown key 'postion' \(did you mean 'position'\?\)"):
        load_record(good_csv, columns={"postion": "position"})


def test_duplicate_headers(tmp_path: Path) -> None:
    rows = [r + ",1.0" for r in good_rows()]
    msg = error_of(write(tmp_path, table("time,position,force,force", rows)))
    assert "'force' matches several columns (3, 4" in msg


def test_nan_and_inf_name_the_line_and_column(tmp_path: Path) -> None:
    rows = good_rows()
    rows[4] = "0.004,nan,9.0"
    msg = error_of(write(tmp_path, table("time,position,force", rows)))
    assert "line 6 (sample 5), column 'position' (header 'position') is NaN" in msg
    rows = good_rows()
    rows[7] = "0.007,0.0,-inf"
    assert "line 9 (sample 8), column 'force' (header 'force') is infinite" in error_of(
        write(tmp_path, table("time,position,force", rows), "inf.csv"))


def test_non_numeric_and_empty_cells(tmp_path: Path) -> None:
    rows = good_rows()
    rows[2] = "0.002,abc,7.0"
    assert "line 4 (sample 3), column 'position' (header 'position'): 'abc' is not a number" in error_of(
        write(tmp_path, table("time,position,force", rows)))
    rows = good_rows()
    rows[3] = "0.003,,7.0"
    assert "line 5 (sample 4), column 'position' (header 'position'): an empty cell is not a number" in error_of(
        write(tmp_path, table("time,position,force", rows), "empty_cell.csv"))
    rows = good_rows()
    rows[3] = "0.003;0.0;7.0"
    assert "line 5 has 1 fields, the header has 3" in error_of(
        write(tmp_path, table("time,position,force", rows), "ragged.csv"))


def test_text_in_an_unused_column_is_fine(tmp_path: Path) -> None:
    rows = [r + ",ok" for r in good_rows()]
    d = load_record(write(tmp_path, table("time,position,force,status", rows)))
    assert d.meta["ignored_columns"] == ["status"]


def test_time_not_strictly_increasing(tmp_path: Path) -> None:
    rows = good_rows()
    rows[9] = rows[10] = "0.009,0.0,1.0"
    assert "line 12 (sample 11), time (header 'time') repeats: 0.009 s after 0.009 s" in error_of(
        write(tmp_path, table("time,position,force", rows)))
    rows = good_rows()
    rows[10] = "0.0005,0.0,1.0"
    assert "line 12 (sample 11), time (header 'time') goes backwards" in error_of(
        write(tmp_path, table("time,position,force", rows), "back.csv"))


def test_too_few_samples(tmp_path: Path) -> None:
    msg = error_of(write(tmp_path, table("time,position,force", good_rows(MIN_SAMPLES - 1))))
    assert f"{MIN_SAMPLES - 1} samples, expected at least {MIN_SAMPLES}" in msg
    load_record(write(tmp_path, table("time,position,force", good_rows(MIN_SAMPLES)), "enough.csv"))


def test_constant_position(tmp_path: Path) -> None:
    rows = [f"{0.001 * i},0.125,1.0" for i in range(30)]
    assert "position (header 'position') is constant (0.125 m)" in error_of(
        write(tmp_path, table("time,position,force", rows)))


def test_units_suspected(tmp_path: Path) -> None:
    rows = [f"{0.001 * i},{float(30.0 * np.sin(0.2 * i))!r},1.0" for i in range(30)]  # +-30 mm written as m
    msg = error_of(write(tmp_path, table("time,pos,force", rows)), columns={"position": "pos"})
    assert "position (header 'pos') spans" in msg and "--column position=pos:mm" in msg
    rows = [f"{0.001 * i},{-110.0 + 0.001 * i!r},1.0" for i in range(30)]  # absolute mm reading as m
    assert "reaches 110 m" in error_of(write(tmp_path, table("time,position,force", rows), "abs.csv"))
    rows = [f"{0.001 * i},{1e-3 * i},1.0,{250.0}" for i in range(30)]  # mm/s written as m/s
    msg = error_of(write(tmp_path, table("time,position,force,velocity", rows), "speed.csv"))
    assert "velocity (header 'velocity') reaches 250 m/s" in msg and "velocity=velocity:mm/s" in msg
    load_record(write(tmp_path, table("time,position,force", [f"{0.001 * i},{0.2 * i},1.0" for i in range(25)]),
                      "long_axis.csv"))  # 4.8 m of travel is still believed


def test_unknown_and_wrong_units(tmp_path: Path, good_csv: Path) -> None:
    assert "unknown unit 'furlong' for position; expected one of m, cm, mm, um, nm" in error_of(
        good_csv, columns={"position": "position:furlong"})
    assert "unit 'mm' is a length unit, expected a force unit for force: one of N, kN, mN, uN" in error_of(
        good_csv, columns={"force": "force:mm"})
    rows = good_rows()
    assert "unknown unit 'inch' for position" in error_of(
        write(tmp_path, table("time,position [inch],force", rows), "inch.csv"))
    assert "column 'force' (header 'u [V]') is in V, expected N; give --force-gain G" in error_of(
        write(tmp_path, table("time,position,u [V]", rows), "volts.csv"), columns={"force": "u"})


@pytest.mark.parametrize("gain", [0.0, float("nan"), float("inf"), float("-inf"), "ten"])
def test_bad_force_gain(good_csv: Path, gain: float) -> None:
    with pytest.raises(InputError, match=r"'force_gain' parameter must be a finite non-zero number .* Got "
                                         r"(0\.0|nan|inf|-inf|'ten') instead"):
        load_record(good_csv, force_gain=gain)


def test_mat_variable_checks(tmp_path: Path) -> None:
    t = np.arange(30) * 1e-3
    base = {"t": t[:, None], "qm": (1e-3 * t)[None, :], "vir": np.ones((30, 1))}
    columns = {"time": "t", "position": "qm", "force": "vir"}
    good = tmp_path / "good.mat"
    savemat(good, base)
    d = load_record(good, columns=columns, force_gain=2.0)
    assert d.n_samples == 30 and np.all(d.force == 2.0)  # row and column vectors both load

    def bad(name: str, **variables: object) -> str:
        path = tmp_path / name
        savemat(path, {**base, **variables})
        return error_of(path, columns=columns)

    assert "variable 'qm' (position) has shape (30, 2), expected a vector" in bad("matrix.mat", qm=np.ones((30, 2)))
    assert "variable 'vir' (force) has 29 samples, expected 30" in bad("short.mat", vir=np.ones((29, 1)))
    assert "variable 'vir' (force) is text" in bad("text.mat", vir="thirty")
    nan = np.ones((30, 1))
    nan[6] = np.nan
    assert "row 7, variable 'vir' (force) is NaN" in bad("nan.mat", vir=nan)
    msg = error_of(good)
    assert "no variable for 'time' [s]; variables found: 't', 'qm', 'vir'; map one with --column time=t" in msg
    assert "mapped variable 'x' (for position) does not exist" in error_of(good, columns={**columns, "position": "x"})


def test_emps_without_gain(tmp_path: Path) -> None:
    path = tmp_path / "no_gain.mat"
    t = np.arange(30) * 1e-3
    savemat(path, {"t": t, "qm": t, "qg": t, "vir": t})
    with pytest.raises(InputError, match=r"no_gain.mat: no scalar variable 'gtau'"):
        load_emps(path)
    assert load_emps(path, force_gain=EMPS_GAIN).meta["force_gain_from"] == "force_gain argument"
    with pytest.raises(InputError, match="not a MATLAB .mat file"):
        load_emps(TRIBOMETER)


# --------------------------------------------------------------------------- separators, decimal commas, facts


def test_semicolon_and_decimal_comma_scope_export(tmp_path: Path) -> None:
    rows = [f"{0.001 * i:.3f};{1e-4 * i:.6f};{1.5 + 0.25 * i:.2f}".replace(".", ",") for i in range(40)]
    d = load_record(write(tmp_path, "# scope export\n" + table("time;position;force", rows), "scope.csv"))
    assert d.meta["delimiter"] == ";" and d.meta["decimal"] == ","
    assert d.time[7] == float("0.007") and d.position[3] == float("0.000300") and d.force[2] == 2.0
    assert d.meta["samples"] == 40 and d.meta["sample_rate_hz"] == pytest.approx(1000.0)
    assert d.meta["duration_s"] == pytest.approx(0.039)
    assert d.describe() == "40 samples, 0.04 s at 1000 Hz"
    # the smallest European file of the issue: "time;position;force\n0,000;0,0;1,5"
    first = error_of(write(tmp_path, "time;position;force\n0,000;0,0;1,5\n", "one.csv"))
    assert "1 samples, expected at least 20" in first


def test_tab_separated_with_decimal_commas_and_the_fast_reader(tmp_path: Path) -> None:
    rows = good_rows()
    base = load_record(write(tmp_path, table("time,position,force", rows), "base.csv"))
    tabbed = [r.replace(",", "\t").replace(".", ",") for r in rows]
    d = load_record(write(tmp_path, table("time\tposition\tforce", tabbed), "tab.txt"))
    assert d.meta["delimiter"] == "\t" and d.meta["decimal"] == "," and d.meta["reader"] == "pandas"
    for key in ("time", "position", "force"):
        np.testing.assert_array_equal(getattr(d, key), getattr(base, key))
    assert base.meta["reader"] == "pandas" and base.meta["decimal"] == "."


def test_decimal_point_in_a_decimal_comma_file_names_the_cell(tmp_path: Path) -> None:
    rows = [f"{0.001 * i:.3f};{1e-4 * i:.6f};1,5".replace(".", ",") for i in range(30)]
    rows[25] = "0,025;0.0025;1,5"
    msg = error_of(write(tmp_path, table("time;position;force", rows)))
    assert "line 27 (sample 26), column 'position' (header 'position'): '0.0025' is not a number" in msg
    assert "decimal commas" in msg


def test_comment_after_the_header_uses_the_precise_reader(tmp_path: Path) -> None:
    rows = good_rows()
    d = load_record(write(tmp_path, table("time,position,force", rows[:5] + ["# note"] + rows[5:])))
    assert d.meta["reader"] == "python" and d.meta["comments"] == ["note"]


def test_ragged_row_in_an_unused_column_is_refused(tmp_path: Path) -> None:
    """pandas with usecols would drop the missing field silently; the separator count catches it."""
    rows = [r + ",1.0" for r in good_rows()]
    rows[12] = rows[12].rsplit(",", 1)[0]
    assert "line 14 has 3 fields, the header has 4 (','-separated)" in error_of(
        write(tmp_path, table("time,position,force,extra", rows)))
    rows = [r + ",1.0" for r in good_rows()]
    rows[3] += ",7"
    assert "line 5 has 5 fields, the header has 4" in error_of(
        write(tmp_path, table("time,position,force,extra", rows), "long.csv"))


# --------------------------------------------------------------------------- suspect time grids


def test_time_in_milliseconds_is_warned_with_the_fix(tmp_path: Path) -> None:
    rows = [f"{i},{float(1e-4 * np.sin(0.3 * i))!r},{5.0 + i}" for i in range(200)]  # 1 ms steps written as ms
    path = write(tmp_path, table("t,position,force", rows))
    with pytest.warns(DataWarning, match=r"median step 1 s \(1 Hz\).*--column time=t:ms"):
        d = load_record(path, columns={"time": "t"})
    assert any("--column time=t:ms" in w for w in d.meta["warnings"])
    with warnings.catch_warnings():
        warnings.simplefilter("error", DataWarning)
        fixed = load_record(path, columns={"time": "t:ms"})
    assert fixed.sample_time == pytest.approx(1e-3) and fixed.meta["warnings"] == []


def test_a_sample_index_time_column_takes_the_sample_time_as_its_unit(tmp_path: Path) -> None:
    rows = [f"{i},{float(1e-4 * np.sin(0.3 * i))!r},{5.0 + i}" for i in range(200)]  # a 2 kHz logger's index
    path = write(tmp_path, table("Sample,position,force", rows), "index.csv")
    with pytest.warns(DataWarning, match=r"if it counts samples, give the sample time as its unit: --column "
                                         r"time=Sample:0\.5ms for a 2 kHz logger"):
        load_record(path, columns={"time": "Sample"})
    with warnings.catch_warnings():
        warnings.simplefilter("error", DataWarning)
        d = load_record(path, columns={"time": "Sample:0.5ms"})
    assert d.sample_time == pytest.approx(5e-4) and d.time[-1] == pytest.approx(199 * 5e-4)
    assert load_record(path, columns={"time": "Sample:250 us"}).sample_time == pytest.approx(2.5e-4)
    message = error_of(path, columns={"time": "Sample:0ms"})
    assert "unknown unit '0ms' for time" in message and "a positive number before one of them: 0.5ms" in message


def test_non_uniform_time_is_warned_with_figures(tmp_path: Path) -> None:
    t = np.arange(1000) * 1e-3
    keep = np.ones(1000, bool)
    keep[100:400] = False  # 30 % of the rows missing
    rows = [f"{float(ti)!r},{float(1e-4 * np.sin(30 * ti))!r},1.0" for ti in t[keep]]
    with pytest.warns(DataWarning, match=r"non-uniform grid: 300 of the 1000 samples \(30 %\).*median step 0.001 s"):
        load_record(write(tmp_path, table("time,position,force", rows)))
    rng = np.random.default_rng(4)
    jitter = np.cumsum(rng.uniform(0.8e-3, 1.2e-3, 1000))  # steps +-20 %
    rows = [f"{float(ti)!r},{float(1e-4 * np.sin(30 * ti))!r},1.0" for ti in jitter]
    with pytest.warns(DataWarning, match=r"steps \(\d+(\.\d+)? %\) differ from the median step .* by more than 5 %"):
        load_record(write(tmp_path, table("time,position,force", rows), "jitter.csv"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", DataWarning)
        load_record(write(tmp_path, table("time,position,force", good_rows(1000)), "uniform.csv"))


def test_a_few_missing_samples_are_warned_naming_where(tmp_path: Path) -> None:
    # 3 samples of 46 575 missing (0.006 %): far below the 1 % of irregular steps, still a gap
    t = np.delete(np.arange(46575.0), [1000, 1001, 4999]) / 1000
    rows = [f"{float(ti)!r},{float(1e-4 * np.sin(30 * ti))!r},1.0" for ti in t]
    with pytest.warns(DataWarning) as caught:
        d = load_record(write(tmp_path, table("time,position,force", rows), "missing.csv"))
    message = " ".join(str(w.message) for w in caught)
    assert ("non-uniform grid: 3 of the 46575 samples (0.00644 %) the time span holds at the median step 0.001 s, "
            "in 2 gaps (2 after sample 1000 at t = 0.999 s, 1 after sample 4997 at t = 4.998 s), are missing"
            in message)
    assert len(d.meta["warnings"]) == 1


def test_shipped_records_load_without_warnings_and_describe_themselves() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", DataWarning)
        d = load_record(DATA / "presliding.csv")
        tribo = load_record(TRIBOMETER)
        emps = load_record(EMPS)
    assert d.describe() == "60501 samples, 60.5 s at 1000 Hz"
    assert tribo.describe() == "40410 samples, 202.0 s at 200 Hz"
    assert emps.describe() == "24841 samples, 24.84 s at 1000 Hz"
    assert emps.meta["sample_rate_hz"] == pytest.approx(1e3, rel=1e-4)


# --------------------------------------------------------------------------- gains, overflow, huge cells


def test_negative_force_gain_flips_the_sign(good_csv: Path) -> None:
    plain = load_record(good_csv)
    flipped = load_record(good_csv, force_gain=-10)
    np.testing.assert_array_equal(flipped.force, -10.0 * plain.force)
    assert flipped.meta["force_gain"] == -10.0 and flipped.meta["conversion"]["force"]["force_gain"] == -10.0


def test_values_overflowing_with_the_gain_are_refused(tmp_path: Path) -> None:
    rows = good_rows()
    rows[6] = "0.006,0.0,1e10"
    msg = error_of(write(tmp_path, table("time,position,force", rows)), force_gain=1e300)
    assert ("line 8 (sample 7), column 'force' (header 'force'): 10000000000.0 overflows to inf "
            "with the force gain 1e+300") in msg
    msg = error_of(write(tmp_path, table("time,position,force", good_rows()), "plain.csv"), force_gain=1e300)
    assert "force (header 'force') reaches 3.4e+301 N, implausible for a drive (limit 1e+15 N)" in msg


def test_a_cell_over_128_kib_gives_one_line(tmp_path: Path) -> None:
    for filler in ("a", "1"):
        rows = good_rows()
        rows[5] = "0.005," + filler * (200 * 1024) + ",7.0"
        msg = error_of(write(tmp_path, table("time,position,force", rows), f"huge_{filler}.csv"))
        assert "line 7: a cell longer than 131072 characters; expected numbers" in msg


# --------------------------------------------------------------------------- readers and memory


@pytest.mark.parametrize("name", sorted(p.name for p in DATA.glob("*.csv")))
def test_pandas_reader_gives_the_precise_readers_floats(name: str) -> None:
    from ident.data.formats import read_table
    from ident.data.tables import read_columns

    path = DATA / name
    columns = [(i, f"column {n!r}") for i, n in enumerate(read_table(path).names)]
    fast = read_columns(read_table(path), columns, engine="pandas")
    precise = read_columns(read_table(path), columns, engine="python")
    for a, b in zip(fast, precise, strict=True):
        assert a.dtype == b.dtype == np.float64
        assert np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))
    assert load_record(path).meta["reader"] == "pandas"


def test_reading_a_large_table_stays_within_four_times_the_file(tmp_path: Path) -> None:
    """Peak Python-visible allocation while loading 2e5 rows (tracemalloc sees numpy's buffers).

    The former reader (rows as lists of Python strings) peaked at 9.7 times the file."""
    import tracemalloc

    n = 200_000
    t = np.arange(n) * 1e-3
    body = np.column_stack([t, 1e-3 * np.sin(2 * np.pi * t), 20.0 * np.cos(2 * np.pi * t)])
    path = tmp_path / "big.csv"
    with path.open("w") as handle:
        handle.write("time,position,force\n")
        np.savetxt(handle, body, delimiter=",", fmt="%.17g")
    size = path.stat().st_size
    small = tmp_path / "small.csv"
    small.write_text(table("time,position,force", good_rows()))
    load_record(small)  # first use: imports and the readers' one-time set-up are not part of the figure
    tracemalloc.start()
    try:
        d = load_record(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert d.n_samples == n and d.meta["reader"] == "pandas"
    assert peak < 4 * size, f"peak {peak / 1e6:.1f} MB for a {size / 1e6:.1f} MB file"


# --------------------------------------------------------------------------- only some columns


def test_load_columns_reads_a_time_position_reference(tmp_path: Path) -> None:
    rows = [f"{0.001 * i!r},{0.01 * i!r}" for i in range(50)]
    path = write(tmp_path, table("time,position [mm]", rows), "ref.csv")
    ref = load_columns(path)
    assert sorted(ref.values) == ["position", "time"] and ref.position[10] == pytest.approx(1e-4, rel=1e-15)
    assert ref.meta["units"] == {"time": "s", "position": "mm"} and ref.describe() == "50 samples, 0.05 s at 1000 Hz"
    assert "no column for 'force' [N]" in error_of(path)
    with pytest.raises(InputError, match="'required' parameter must list distinct contract columns"):
        load_columns(path, required=("position",))
    with pytest.raises(InputError, match="no column for 'velocity'"):
        load_columns(path, required=("time", "position", "velocity"))
    rows = [f"{0.001 * i!r},{0.01 * i!r},oops" for i in range(50)]
    extra = load_columns(write(tmp_path, table("time,position,force", rows), "extra.csv"))
    assert "force" not in extra.values  # an unread column is never parsed


# --------------------------------------------------------------------------- preprocessing


def test_derivatives_is_the_default_preprocessing() -> None:
    from ident.data import Preprocessing, derivatives

    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.9e-3, 1.1e-3, 3000))
    x = np.cumsum(rng.normal(size=3000)) * 1e-6
    v, a = derivatives(t, x, 40.0)
    p = Preprocessing(cutoff_hz=40.0).apply(t, x)
    assert np.array_equal(v, p.velocity) and np.array_equal(a, p.acceleration)
    assert p.to_dict()["cutoff_hz"] == 40.0 and Preprocessing().to_dict()["padlen"] == 150


def test_preprocessing_expresses_the_inverse_dynamics_and_gms_settings() -> None:
    """The filter-differentiate-trim-decimate chain written out with scipy gives the same numbers (to
    rounding: the product filters in second-order sections, scipy's filtfilt in (b, a) form)."""
    from scipy.signal import butter, decimate, filtfilt

    from ident.data import Preprocessing

    rng = np.random.default_rng(8)
    n = 4000
    t = np.arange(n) * 1e-3
    x = np.cumsum(rng.normal(size=n)) * 1e-6
    f = rng.normal(size=n)
    fs = 1.0 / float(np.median(np.diff(t)))
    fc = 100.0
    b, a = butter(4, fc / (0.5 * fs))
    vel = np.gradient(filtfilt(b, a, x), t)
    acc = np.gradient(vel, t)
    nb, q = round(5 * fs / fc), round(fs / fc)
    keep = slice(nb, n - nb)
    cols = decimate(np.column_stack([f[keep], acc[keep], vel[keep]]), q, ftype="iir", zero_phase=True, axis=0)
    p = Preprocessing(cutoff_hz=fc, padlen=None, border=None, decimation=None).apply(t, x, f)
    d = p.decimated()
    assert (p.border, p.decimation, d.time.size) == (50, 10, 390)
    def same(ours: np.ndarray, theirs: np.ndarray) -> bool:
        return bool(np.abs(ours - theirs).max() <= 1e-10 * np.abs(theirs).max())

    assert same(p.velocity, vel[keep]) and same(p.acceleration, acc[keep])
    assert same(d.force, cols[:, 0]) and same(d.acceleration, cols[:, 1])
    assert same(d.velocity, cols[:, 2]) and np.array_equal(d.time, t[keep][::q])
    g = Preprocessing(cutoff_hz=80.0, filter_force=True).apply(t, x, f)
    b, a = butter(4, 80.0 / (0.5 * fs))
    assert same(g.force, filtfilt(b, a, f, padlen=30))
    with pytest.raises(InputError, match=r"'cutoff_hz' parameter must be in \(0, 500"):
        Preprocessing(cutoff_hz=600.0).apply(t, x)
    for bad in ({"order": 0}, {"method": "savgol"}, {"cutoff_hz": -1.0}, {"decimation": 0}, {"border": -2}):
        with pytest.raises(InputError, match="parameter must be"):
            Preprocessing(**bad)
