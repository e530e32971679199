"""File formats: detection, MATLAB ``.mat`` files, the EMPS benchmark and the tribometer record.

A file that starts with a MATLAB header (or ends in ``.mat``) is read with
:func:`scipy.io.loadmat`; anything else is a text table (:mod:`ident.data.tables`).
The EMPS record is recognised by its variables (``t``, ``qm``, ``qg``, ``vir``,
``gtau``), the tribometer record by its four headers.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType

import numpy as np
from numpy.typing import NDArray

from ident.data.dataset import Dataset
from ident.data.records import (
    Column,
    check_finite,
    check_samples,
    check_time,
    contract_columns,
    layout_meta,
    raw_values,
    to_si,
    warn,
)
from ident.data.tables import Table, open_binary, text_table
from ident.data.units import CONTRACT_COLUMNS, REQUIRED_COLUMNS, axis_of_columns, split_header
from ident.errors import InputError

__all__ = ["DEFAULT_LOAD_FRACTION", "contract_dataset", "emps_dataset", "is_emps", "is_tribometer", "read_table",
           "tribometer_dataset"]

#: Default of ``load_fraction`` in :func:`ident.data.load_tribometer`.
DEFAULT_LOAD_FRACTION = 0.99

_MAT_SIGNATURE = b"MATLAB "
_EMPS_COLUMNS = MappingProxyType({"time": "t", "position": "qm", "force": "vir", "reference": "qg"})
# The shipped tribometer file: header names (lower case, without units) -> role.
_TRIBOMETER_HEADERS = MappingProxyType(
    {"time": "time", "normal": "normal", "position": "position", "friction": "friction"})


def read_table(path: str | os.PathLike) -> Table:
    """Read ``path`` as a MAT file (by signature or ``.mat`` ending) or as the layout of a text table."""
    p = Path(path)
    with open_binary(p) as handle:
        try:
            head = handle.read(len(_MAT_SIGNATURE))
        except OSError as exc:
            raise InputError(f"{p}: cannot read the file ({exc.strerror or exc})") from None
        if not head:
            raise InputError(f"{p}: the file is empty, expected a header row and data rows")
        if head.startswith(_MAT_SIGNATURE) or p.suffix.lower() == ".mat":
            return _mat_table(p, head + handle.read())
    return text_table(p)


def _mat_table(path: Path, raw: bytes) -> Table:
    from scipy.io import loadmat

    if raw.startswith(b"MATLAB 7.3"):
        raise InputError(f"{path}: MATLAB v7.3 (HDF5) files are not supported; "
                         f"save the variables with save(..., '-v7') as a MAT v5/v7 file")
    try:
        content = loadmat(io.BytesIO(raw), squeeze_me=False, mat_dtype=False)
    except Exception as exc:  # noqa: BLE001 - scipy raises several types for corrupt or foreign files
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"{path}: not a readable MATLAB .mat file ({reason})") from None
    variables = {k: v for k, v in content.items() if not k.startswith("__")}
    table = Table(path=path, kind="mat", names=tuple(variables), variables=variables)
    table._cache["layout_hint"] = _mat_layout_hint(variables)
    return table


def _mat_layout_hint(variables: Mapping[str, object]) -> str:
    """What to do with matrices and structs, which no column mapping can pick apart ("" when none)."""
    for name, value in variables.items():
        if not isinstance(value, np.ndarray):
            continue
        if value.dtype.names:
            fields = ", ".join(value.dtype.names[:6])
            return (f"{name!r} is a struct ({fields}): save its fields as variables of their own "
                    f"(save(file, '-struct', '{name}'))")
        if value.dtype.kind in "biuf" and value.ndim == 2 and min(value.shape) > 1:
            rows, cols = value.shape
            return (f"{name!r} is a {rows}x{cols} matrix: save each column as a vector of its own "
                    f"(t = {name}(:, 1); x = {name}(:, 2); ...)")
    return ""


# --------------------------------------------------------------------------- contract records


def contract_dataset(table: Table, mapping: Mapping[str, str], force_gain: float | None, fmt: str,
                     extra_meta: Mapping | None = None, axis: str | None = None) -> Dataset:
    """A :class:`Dataset` of the contract columns of ``table`` (time, position, force and the optional ones)."""
    optional = tuple(k for k in CONTRACT_COLUMNS if k not in REQUIRED_COLUMNS)
    resolved, values, notes, messages = contract_columns(table, mapping, force_gain, REQUIRED_COLUMNS, optional,
                                                         axis)
    meta = _meta(table, resolved, notes, force_gain, fmt, messages, values["time"], extra_meta)
    if axis == "rotary":
        meta["axis"] = "rotary"
    return Dataset(source=table.label, meta=meta, axis=meta.get("axis", "linear"), **values)


def _meta(table: Table, resolved: Mapping[str, Column], notes: Mapping[str, dict], force_gain: float | None,
          fmt: str, messages: list[str], time: NDArray[np.float64], extra_meta: Mapping | None) -> dict:
    used = {col.index for col in resolved.values()}
    meta: dict = {
        "format": fmt,
        "file": table.path.name,
        "columns": {key: col.name for key, col in resolved.items()},
        "units": {key: note["unit"] for key, note in notes.items()},
        "conversion": dict(notes),
        "force_gain": force_gain,
        "ignored_columns": [n for i, n in enumerate(table.names) if i not in used],
        "comments": list(table.comment_lines()),
        "warnings": messages,
        **layout_meta(table, time),
    }
    if axis_of_columns({key: col.unit for key, col in resolved.items()}, table.label) == "rotary":
        meta["axis"] = "rotary"
    if extra_meta:
        meta.update(extra_meta)
    return meta


# --------------------------------------------------------------------------- EMPS


def is_emps(table: Table) -> bool:
    """Whether ``table`` is a MAT file with the EMPS variables."""
    return table.kind == "mat" and {"t", "qm", "qg", "vir", "gtau"} <= set(table.names)


def emps_dataset(table: Table, gain: float | None) -> Dataset:
    """The EMPS record: ``t``, ``qm``, ``qg``, ``gtau * vir`` (or ``gain * vir``)."""
    scalars: dict[str, float] = {}
    for name in ("gtau", "kp", "kv"):
        value = table.variables.get(name)
        if isinstance(value, np.ndarray) and value.size == 1 and value.dtype.kind in "biuf":
            scalars[name] = float(value.ravel()[0])
    source = "force_gain argument"
    if gain is None:
        if "gtau" not in scalars:
            raise InputError(f"{table.label}: no scalar variable 'gtau' (drive gain, N/V); "
                             f"give the force gain explicitly (--force-gain 35.15065188; "
                             f"force_gain=35.15065188 in Python)")
        gain = scalars["gtau"]
        if not (math.isfinite(gain) and gain > 0.0):
            raise InputError(f"{table.label}: variable 'gtau' (drive gain) is {gain!r}, expected a positive N/V")
        source = "gtau in the file"
    return contract_dataset(table, _EMPS_COLUMNS, gain, fmt="mat",
                            extra_meta={"emps": scalars, "force_gain_from": source})


# --------------------------------------------------------------------------- tribometer


def is_tribometer(table: Table) -> bool:
    """Whether ``table`` is a text table with the tribometer's four headers."""
    plain = sorted(split_header(n)[0].casefold() for n in table.names)
    return table.kind == "csv" and plain == sorted(_TRIBOMETER_HEADERS)


def tribometer_dataset(table: Table, *, loaded_only: bool, load_fraction: float) -> Dataset:
    """The tribometer record in SI, friction sign flipped, optionally only its loaded part."""
    roles = {split_header(n)[0].casefold(): i for i, n in enumerate(table.names)}
    dimension_key = {"time": "time", "position": "position", "friction": "friction", "normal": "force"}
    columns: dict[str, Column] = {}
    for role, index in roles.items():
        name = table.names[index]
        unit = split_header(name)[1]
        columns[role] = Column(dimension_key[role], name, index, unit, "header" if unit else "none")
    by_key = raw_values(table, list(columns.values()))
    values: dict[str, NDArray[np.float64]] = {}
    units: dict[str, str] = {}
    for role, col in columns.items():
        si, note = to_si(table, col, by_key[col.key], None)
        check_finite(table, col, by_key[col.key], si, None)
        values[role], units[role] = si, note["unit"]
    check_samples(table.label, values["time"].size)
    check_time(table, columns["time"], values["time"])
    normal = values["normal"]
    largest = float(np.max(normal))
    if largest <= 0.0:
        raise InputError(f"{table.label}: normal load (header {columns['normal'].name!r}) is never positive; "
                         f"expected a loaded contact")
    plateau = float(np.median(normal[normal >= 0.5 * largest]))
    threshold = load_fraction * plateau
    if loaded_only:
        loaded = np.flatnonzero(normal >= threshold)
        keep = slice(int(loaded[0]), int(loaded[-1]) + 1)
    else:
        keep = slice(0, normal.size)
    time, position = values["time"][keep], values["position"][keep]
    friction = -values["friction"][keep]
    kept_normal = normal[keep]
    check_samples(f"{table.label} (loaded part)", time.size)
    if np.ptp(position) == 0.0:
        raise InputError(f"{table.label}: position (header {columns['position'].name!r}) is constant; "
                         f"expected a reciprocating pin")
    messages = []
    if loaded_only and float(np.min(kept_normal)) < threshold:
        messages.append(f"the normal load dips to {float(np.min(kept_normal)):.4g} N inside the loaded part "
                        f"(threshold {threshold:.4g} N)")
    warn(table.label, messages)
    meta: dict = {
        "format": "tribometer",
        "file": table.path.name,
        "columns": {"time": columns["time"].name, "position": columns["position"].name,
                    "force": columns["friction"].name, "friction": columns["friction"].name,
                    "normal_load": columns["normal"].name},
        "units": units,
        "sign": ("flipped: force = friction = -(file's friction column) so that friction has the sign of "
                 "velocity; the rig measures friction directly, there is no motor force"),
        "normal_load": {"plateau": plateau, "mean": float(np.mean(kept_normal)),
                        "min": float(np.min(kept_normal)), "max": float(np.max(kept_normal)), "unit": "N"},
        "loaded_only": loaded_only,
        "load_fraction": load_fraction,
        "load_threshold": threshold,
        "loaded_window": [float(time[0]), float(time[-1])],
        "comments": list(table.comment_lines()),
        "warnings": messages,
        **layout_meta(table, time),
    }
    return Dataset(time=time, position=position, force=friction.copy(), friction=friction,
                   source=str(table.path), meta=meta)
