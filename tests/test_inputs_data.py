"""Records made in memory are checked as files are; loader hints for common layouts; library advice in both names.

Each bad record is refused in one InputError line naming the column and the sample, with the words
``load_record`` uses for the same data in a file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.io import savemat

from ident.data import Columns, Dataset, load_frame, load_record
from ident.errors import InputError
from ident.fitting.plant import fit_plant
from ident.fitting.static import fit_static, validate_static

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "data" / "constant_velocity.csv"


@pytest.fixture(scope="module")
def frame() -> pd.DataFrame:
    return pd.read_csv(RECORD, comment="#")


def _dataset(frame: pd.DataFrame, **changes: np.ndarray) -> Dataset:
    cols = {"time": frame.time.to_numpy(), "position": frame.position.to_numpy(), "force": frame.force.to_numpy(),
            "reference": frame.reference.to_numpy()}
    cols.update(changes)
    return Dataset(**cols)


@pytest.mark.parametrize("column", ["time", "position", "force", "reference"])
def test_nan_in_memory_is_refused_naming_column_and_sample(frame: pd.DataFrame, column: str) -> None:
    values = frame[column].to_numpy().copy()
    values[1000] = np.nan
    with pytest.raises(InputError, match=rf"^Dataset: index 1000 \(sample 1001\), column '{column}' is NaN; "
                                         r"expected finite numbers$"):
        _dataset(frame, **{column: values})


def test_inf_and_reversed_time_are_refused(frame: pd.DataFrame) -> None:
    force = frame.force.to_numpy().copy()
    force[3] = np.inf
    with pytest.raises(InputError, match=r"index 3 \(sample 4\), column 'force' is infinite"):
        _dataset(frame, force=force)
    with pytest.raises(InputError, match=r"column 'time' goes backwards: .*expected strictly increasing time"):
        _dataset(frame, time=frame.time.to_numpy()[::-1].copy())
    with pytest.raises(InputError, match=r"column 'time' repeats"):
        _dataset(frame, time=np.r_[0.0, 0.0, frame.time.to_numpy()[2:]])


def test_fits_refuse_a_record_in_mm_given_as_m(frame: pd.DataFrame) -> None:
    d = _dataset(frame, position=frame.position.to_numpy() * 1000, reference=frame.reference.to_numpy() * 1000)
    with pytest.raises(InputError, match=r"column 'position' spans 65.7 m, implausible .*\(divide by 1000\)$"):
        fit_static(d)
    with pytest.raises(InputError, match=r"implausible"):
        fit_plant(d)
    # The same numbers in a file: load_record refuses them too (one check, two routes).
    with pytest.raises(InputError, match=r"spans 65.7 m"):
        d.check()


def test_too_short_a_record_is_refused_before_the_fit() -> None:
    t = np.arange(10) * 1e-3
    d = Dataset(time=t, position=1e-3 * t, force=np.ones(10))
    with pytest.raises(InputError, match=r"^Dataset: 10 samples, expected at least 20$"):
        fit_static(d)


def test_wrong_shapes_and_types_are_named() -> None:
    t = np.arange(30) * 1e-3
    with pytest.raises(InputError, match=r"column 'force' has shape \(29,\)"):
        Dataset(time=t, position=t, force=t[1:])
    with pytest.raises(InputError, match=r"column 'force' must be a 1-D array of real numbers \[N\]; got str"):
        Dataset(time=t, position=t, force="twenty")
    with pytest.raises(InputError, match=r"column 'force' has shape \(\), expected \(30,\)"):
        Dataset(time=t, position=t, force=20.0)


def test_columns_are_checked_too() -> None:
    t = np.arange(30) * 1e-3
    with pytest.raises(InputError, match=r"index 2 \(sample 3\), column 'position' is NaN"):
        Columns(values={"time": t, "position": np.where(t == t[2], np.nan, t)})


def test_from_frame_reads_as_a_file_is(frame: pd.DataFrame, tmp_path: Path) -> None:
    d = Dataset.from_frame(frame)
    assert np.array_equal(d.force, load_record(RECORD).force)
    bad = frame.copy()
    bad.loc[1000, "force"] = np.nan
    with pytest.raises(InputError, match=r"^DataFrame: index 1000 \(sample 1001\), column 'force' is NaN"):
        Dataset.from_frame(bad)
    mm = frame.rename(columns={"position": "x"}).assign(x=frame.position * 1000)
    loaded = load_frame(mm, columns={"position": "x:mm"})
    assert np.allclose(loaded.position, frame.position, rtol=1e-15, atol=0)
    with pytest.raises(InputError, match=r"implausible .* columns=\{'position': 'x:mm'\}"):
        load_frame(mm, columns={"position": "x"})
    with pytest.raises(InputError, match=r"no column for 'position' \[m\]; columns found: .*'x'.*"
                                         r"map one with columns=\{'position': 'x'\}$"):
        load_frame(mm)
    with pytest.raises(InputError, match=r"'frame' parameter must be a pandas DataFrame"):
        load_frame(str(RECORD))


def test_fit_static_and_friends_name_what_they_need(frame: pd.DataFrame) -> None:
    with pytest.raises(InputError, match=r"fit_static: the 'dataset' parameter must be a Dataset .*got DataFrame"):
        fit_static(frame)
    with pytest.raises(InputError, match=r"fit_static: .*got str"):
        fit_static(str(RECORD))
    with pytest.raises(InputError, match=r"fit_plant: the 'dataset' parameter must be a Dataset"):
        fit_plant(frame)
    d = load_record(RECORD)
    with pytest.raises(InputError, match=r"fit_plant: the 'static' parameter must be a static friction map"):
        fit_plant(d, static="static.json")
    with pytest.raises(InputError, match=r"validate_static: the 'result' parameter must be a StaticFitResult"):
        validate_static("static.json", d)


# --------------------------------------------------------------------------- loader hints


def _rows(n: int = 40) -> str:
    return "\n".join(f"{i * 1e-3},{i * 1e-4},{1.0 + i}" for i in range(n)) + "\n"


def test_units_row_under_the_header_gets_a_hint(tmp_path: Path) -> None:
    path = tmp_path / "scope.csv"
    path.write_text("time,position,force\ns,mm,N\n" + _rows())
    with pytest.raises(InputError, match=r"line 2 looks like a row of units under the header \('s', 'mm', 'N'\): "
                                         r"write each unit into its header as 'position \[mm\]'"):
        load_record(path)


def test_units_in_parentheses_are_read(tmp_path: Path) -> None:
    path = tmp_path / "paren.csv"
    path.write_text("time (ms),position (mm),force (N),note (motor)\n"
                    + "\n".join(f"{i},{i * 0.1},{1.0 + i},1" for i in range(40)) + "\n")
    d = load_record(path)
    assert d.meta["units"] == {"time": "ms", "position": "mm", "force": "N"}
    assert d.time[1] == 1e-3 and d.position[1] == 1e-4
    assert "note (motor)" in d.meta["ignored_columns"]


def test_mat_matrix_and_struct_get_a_hint(tmp_path: Path) -> None:
    t = np.arange(40) * 1e-3
    savemat(tmp_path / "m.mat", {"data": np.column_stack([t, 1e-4 * t, np.ones(40)])})
    with pytest.raises(InputError, match=r"'data' is a 40x3 matrix: save each column as a vector of its own") as info:
        load_record(tmp_path / "m.mat")
    assert "--column" not in str(info.value)  # a mapping cannot pick a matrix apart
    with pytest.raises(InputError, match=r"has shape \(40, 3\).*save each column of a matrix as a vector"):
        load_record(tmp_path / "m.mat", columns={"time": "data", "position": "data", "force": "data"})
    savemat(tmp_path / "s.mat", {"rec": {"time": t, "position": 1e-4 * t, "force": np.ones(40)}})
    with pytest.raises(InputError, match=r"'rec' is a struct \(time, position, force\): save its fields"):
        load_record(tmp_path / "s.mat")


# --------------------------------------------------------------------------- advice in both names


def test_library_messages_name_the_python_arguments_too(tmp_path: Path) -> None:
    volts = tmp_path / "v.csv"
    volts.write_text("time,position,u [V]\n" + _rows())
    with pytest.raises(InputError, match=r"give --force-gain G \(newtons per V; force_gain=G in Python\)"):
        load_record(volts, columns={"force": "u"})
    with pytest.raises(InputError, match=r"--column KEY=HEADER, columns=\{KEY: HEADER\} in Python\): unknown key "
                                         r"'positon' \(did you mean 'position'\?\)"):
        load_record(volts, columns={"positon": "position"})
    with pytest.raises(InputError, match=r"map one with --column force='u \[V\]' "
                                         r"\(columns=\{'force': 'u \[V\]'\} in Python\)"):
        load_record(volts)
    twice = tmp_path / "twice.csv"
    twice.write_text("time,position,force,Force\n" + "\n".join(f"{i * 1e-3},{i * 1e-4},1,2" for i in range(40)))
    with pytest.raises(InputError, match=r"name the one to use with --column force=force "
                                         r"\(columns=\{'force': 'force'\} in Python\)"):
        load_record(twice)
    mm = tmp_path / "mm.csv"
    mm.write_text("time,x,force\n" + "\n".join(f"{i * 1e-3},{i * 1.0},1" for i in range(40)))
    with pytest.raises(InputError, match=r"use --column position=x:mm \(columns=\{'position': 'x:mm'\} in Python\)"):
        load_record(mm, columns={"position": "x"})


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"estimate_mass": "no"}, r"'estimate_mass' parameter must be True or False\. Got 'no'"),
    ({"offset": "x"}, r"'offset' parameter must be True or False"),
    ({"compare": "no"}, r"'compare' parameter must be True or False"),
    ({"route": None}, r"'route' parameter must be one of auto, plateaus, inverse-dynamics\. Got None"),
    ({"cutoff_hz": "x", "estimate_mass": True}, r"'cutoff_hz' parameter must be a number in Hz or None\. Got 'x'"),
    ({"decimation": 2.5, "estimate_mass": True}, r"'decimation' parameter must be an int >= 1 or None"),
])
def test_fit_static_options_of_the_wrong_type_are_named(kwargs: dict, match: str) -> None:
    # Each of these used to be read as truthy (or as the plateau route) and fitted without a word.
    with pytest.raises(InputError, match=match):
        fit_static(load_record(RECORD), **kwargs)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"fit_delay": "no"}, r"'fit_delay' parameter must be True or False"),
    ({"min_coherence": "x"}, r"'min_coherence' parameter must be in \(0, 1\)\. Got 'x'"),
    ({"f_max": "x"}, r"'f_max' parameter must be a finite number > 0 \[Hz\]\. Got 'x'"),
])
def test_fit_plant_options_of_the_wrong_type_are_named(kwargs: dict, match: str) -> None:
    with pytest.raises(InputError, match=match):
        fit_plant(load_record(ROOT / "data" / "frf.csv"), **kwargs)


def test_a_dataset_leaves_the_callers_arrays_writable_and_refuses_complex_or_boolean_columns() -> None:
    t = np.arange(100) * 1e-3
    x = 1e-3 * t
    d = Dataset(time=t, position=x, force=np.ones(100))
    x[0] = 1.0  # the caller's array is the caller's
    assert x.flags.writeable and not d.position.flags.writeable
    for bad in (x + 0j, x > 0):
        with pytest.raises(InputError, match="column 'position' must be a 1-D array of real numbers"):
            Dataset(time=t, position=bad, force=np.ones(100))


def test_a_dataset_in_milliseconds_warns_as_a_file_does() -> None:
    from ident.data.records import DataWarning

    t = np.arange(1000) * 1.0  # ms read as s
    d = Dataset(time=t, position=1e-3 * np.sin(t / 100), force=20 * np.sign(np.cos(t / 100)))
    with pytest.warns(DataWarning, match="median step 1 s .*divide it by 1000"):
        d.check()


def test_a_loop_file_without_its_drive_gain_says_it_is_missing() -> None:
    from ident.data.loop import loop_from_dict

    doc = {"format": "ident-loop", "version": 1, "controller": {"name": "pid", "gains": {"bandwidth": 20}},
           "columns": {"time": "t", "reference": "r", "position": "q", "command": "u"}}
    with pytest.raises(InputError) as missing:
        loop_from_dict(doc, "loop.json")
    assert str(missing.value) == ("loop.json: 'drive_gain' is missing; it is required (a number [N/cmd; N m/cmd on a "
                                  "rotary axis])")
    with pytest.raises(InputError, match=r"'drive_gain' must be a number \[N/cmd; N m/cmd on a rotary axis\]\. Got "
                                         r"'x' instead"):
        loop_from_dict(dict(doc, drive_gain="x"), "loop.json")
