"""A model's force along a record: how a user checks any model file on any record.

:func:`predict` drives the friction model sample by sample at the record's velocity
(each sample advances the model one step, at that sample's velocity, over the interval
from the previous sample) and adds the position force ``g(x)`` at the record's position
(:mod:`ident.models.position`; zero for a model without one). The result carries the
columns ``time, position, velocity, friction, position_force, total`` [s, m, m/s, N, N,
N] and the NRMSE against the record's ``friction`` column (of the friction part: the column
of a generated record is the friction without the position force, ``docs/data.md``; the total's
is given too) or, without one, its ``force`` column (of the total).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from ident.data.compare import nrmse
from ident.data.dataset import Columns, Dataset
from ident.errors import InputError
from ident.kernels import friction as kernels
from ident.models.base import FrictionModel
from ident.models.position import split_position
from ident.units import unit_system

COLUMNS = ("time", "position", "velocity", "friction", "position_force", "total")
"""The prediction's columns, in order."""
UNITS = {"time": "s", "position": "m", "velocity": "m/s", "friction": "N", "position_force": "N", "total": "N"}
"""Their SI units."""
OPTIONAL = ("velocity", "friction", "force")
"""Record columns read when present."""


def load_prediction_record(path: str | os.PathLike, columns: Mapping[str, str] | None = None,
                           force_gain: float | None = None, axis: str | None = None) -> Columns:
    """Read ``time`` and ``position`` (required) and ``velocity``, ``friction``, ``force`` (when present), in SI.

    The file is read as by :func:`ident.data.loaders.load_record` (``columns``,
    ``force_gain`` and ``axis`` as there; ``meta["axis"]`` is ``"rotary"`` for a rotary
    axis' record): without a mapping the EMPS MAT files are recognised (force =
    ``gtau * vir``) and so is the tribometer record (its friction with the sign of the
    velocity, the loaded part only, as :func:`ident.data.loaders.load_tribometer` gives
    it). Other records need no ``force`` column here; a record without a position raises
    :class:`~ident.errors.InputError` naming the file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = tempfile.TemporaryDirectory()
    >>> csv = pathlib.Path(folder.name) / "r.csv"
    >>> _ = csv.write_text("time,velocity\\n" + "\\n".join(f"{0.01 * i},0.01" for i in range(30)))
    >>> load_prediction_record(csv)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ident.errors.InputError: ...r.csv: no column for 'position' [m]; headers found: 'time', 'velocity'; ...
    >>> folder.cleanup()
    """
    from ident.data.formats import _meta, read_table
    from ident.data.loaders import known_record
    from ident.data.records import check_force_gain, check_mapping, contract_columns
    from ident.units import check_axis

    gain = check_force_gain(force_gain)
    mapping = check_mapping(columns)
    if axis is not None:
        check_axis(axis)
    table = read_table(path)
    known = known_record(table, mapping, gain, axis)
    if known is not None:
        return Columns(values=known.columns(), source=known.source, meta=known.meta)
    resolved, values, notes, messages = contract_columns(table, mapping, gain, ("time", "position"), OPTIONAL, axis)
    meta = _meta(table, resolved, notes, gain, table.kind, messages, values["time"], None)
    if axis == "rotary":
        meta["axis"] = "rotary"
    return Columns(values=values, source=str(table.path), meta=meta)


@dataclass(frozen=True)
class Prediction:
    """The model's force along a record.

    Attributes
    ----------
    time, position, velocity : ndarray
        The record's time [s] and position [m], and the velocity the model was driven
        with [m/s].
    friction : ndarray
        The friction model's force [N].
    position_force : ndarray
        The position force ``g(x)`` at the record's position [N] (zeros without one).
    total : ndarray
        ``friction + position_force`` [N].
    velocity_source : str
        ``"velocity column"`` or ``"position differences"``.
    measured_name : str or None
        The record's column compared (``friction``, else ``force``).
    measured : ndarray or None
        That column [N].
    nrmse : float or None
        NRMSE of ``total`` against ``measured`` [-].
    nrmse_friction : float or None
        NRMSE of ``friction`` alone against the record's ``friction`` column [-]. The like-for-like
        number (:attr:`compared`) for a model with a position force: a generated record's
        ``friction`` column holds the friction without it.
    model_name : str
        The model's registry name (with ``+ position force`` when it has one).
    source, model_source : str
        The record and the model file.
    axis : {"linear", "rotary"}
        Axis kind (:mod:`ident.units`): on a rotary axis the columns are in rad, rad/s, N m.
    generated : bool
        Whether the record is one of ``ident generate`` (its header says so): its ``friction``
        column is then the true friction, without noise.
    """

    time: NDArray[np.float64]
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    friction: NDArray[np.float64]
    position_force: NDArray[np.float64]
    total: NDArray[np.float64]
    velocity_source: str
    measured_name: str | None = None
    measured: NDArray[np.float64] | None = None
    nrmse: float | None = None
    nrmse_friction: float | None = None
    model_name: str = ""
    source: str = ""
    model_source: str = ""
    axis: str = "linear"
    generated: bool = False

    @property
    def has_position_force(self) -> bool:
        """Whether the model has a position force ``g(x)`` (else :attr:`position_force` is zeros)."""
        return " position force" in self.model_name

    @property
    def compared(self) -> str | None:
        """The predicted column whose NRMSE leads (:attr:`nrmse_compared`): ``friction`` against the
        record's ``friction`` column (friction without the position force, as a generated record
        holds it; the same as the total for a model without one), ``total`` against a ``force``
        column; None without either."""
        return None if self.measured_name is None else ("friction" if self.measured_name == "friction" else "total")

    @property
    def nrmse_compared(self) -> float | None:
        """NRMSE of :attr:`compared` against the record's column [-]."""
        return self.nrmse_friction if self.compared == "friction" else self.nrmse

    def units(self) -> dict[str, str]:
        """Unit of each output column on the record's axis kind (:data:`UNITS` on a linear axis)."""
        from ident.units import render_unit

        return {name: render_unit(unit, self.axis) for name, unit in UNITS.items()}

    def columns(self) -> dict[str, NDArray[np.float64]]:
        """The output columns by name (:data:`COLUMNS`)."""
        return {name: getattr(self, name) for name in COLUMNS}

    def csv_text(self) -> str:
        """The columns as CSV text: header of the column names, then repr-exact floats."""
        cols = self.columns()
        rows = np.column_stack([cols[name] for name in COLUMNS]).tolist()
        units = ", ".join(f"{name} [{self.units()[name]}]" for name in COLUMNS)
        lines = [f"# prediction of {self.model_source or self.model_name} on {self.source or 'the record'}: {units}",
                 ",".join(COLUMNS)]
        lines += [",".join(map(repr, row)) for row in rows]
        return "\n".join(lines) + "\n"

    def report(self) -> str:
        """A few lines: what was predicted, and the NRMSE against the record when it has a force."""
        N = self.units()["friction"]
        lines = [f"{self.model_name} on {self.source or 'the record'}: {len(self.time)} samples, velocity from "
                 f"the {self.velocity_source}" + ("" if self.axis == "linear" else f", {self.axis} axis"),
                 f"  friction {np.min(self.friction):.4g} .. {np.max(self.friction):.4g} {N}, "
                 + (f"position force {np.min(self.position_force):.4g} .. {np.max(self.position_force):.4g} {N}"
                    if self.has_position_force else "no position force in the model")]
        total = 100 * (self.nrmse if self.nrmse is not None else math.nan)
        if self.measured_name is None:
            lines.append("  the record has no friction or force column: no error to report")
        elif self.measured_name == "friction" and self.has_position_force:
            lines += [f"  NRMSE of the friction part against the record's 'friction' column: "
                      f"{100 * (self.nrmse_friction if self.nrmse_friction is not None else math.nan):.3f} %",
                      "    (like for like: a generated record's friction column is the friction without g(x))",
                      f"  NRMSE of the total (friction + g(x)) against it: {total:.3f} %",
                      "    (against friction alone this measures g(x); the number to read when the column includes "
                      "g(x))"]
        else:
            lines.append(f"  NRMSE of the total against the record's '{self.measured_name}' column: {total:.3f} %")
            if self.measured_name == "friction" and self.generated:
                lines.append("  (a generated record: its friction column is the true friction, without noise; the fits "
                             "compare their models with the measured force, noise included, and so give more)")
            if self.measured_name == "force":
                lines.append("  (the force column also holds the inertial force mass a: the error includes it)")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Summary (JSON-ready; the columns are in :meth:`columns`)."""
        return {"model": self.model_name, "model_file": self.model_source, "source": self.source,
                "n_samples": len(self.time), "velocity_source": self.velocity_source, "columns": list(COLUMNS),
                "units": self.units(), "compared_with": self.measured_name, "compared": self.compared,
                "nrmse_compared": self.nrmse_compared, "nrmse": self.nrmse, "nrmse_friction": self.nrmse_friction}

    def plot(self, ax: Any = None) -> Any:
        """Force against time (predicted and measured) and, for a model with one, the position
        force against position.

        Parameters
        ----------
        ax : sequence of matplotlib Axes, optional
            Two Axes (one without a position force). Default: a new figure.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ident.plotting import (
            LEGEND_ABOVE,
            LEGEND_PAD,
            axes_figure,
            inch_margins,
            legend_above,
            new_figure,
            plot_columns,
        )

        rows = 2 if self.has_position_force else 1
        panels = ("force against time", "position force g(x) against position")
        size = (9.0, 3.5 * rows)
        # Fixed margins (no layout engine measuring every text twice): short labels, a legend row above.
        fig, grid = (new_figure(rows, 1, size=size, margins=inch_margins(size, rows, 1, left=0.85, right=0.2,
                                                                         top=0.35 + LEGEND_ABOVE, hgap=0.8))
                     if ax is None else axes_figure(ax, need=rows, panels=", ".join(panels[:rows])))
        axes = list(grid[:, 0])
        # Lines through the extremes of each pixel column: every peak at a few thousand points.
        if self.measured is not None:
            plot_columns(axes[0], self.time, self.measured, color="0.6", lw=0.8, label=f"record: {self.measured_name}")
        if rows == 2:
            plot_columns(axes[0], self.time, self.total, color="C3", lw=0.9, label="predicted total")
            plot_columns(axes[0], self.time, self.friction, color="C0", lw=0.7, ls="--", label="predicted friction")
        else:  # the total is the friction
            plot_columns(axes[0], self.time, self.friction, color="C3", lw=0.9, label="predicted friction (total)")
        axes[0].set_xlabel("time [s]")
        units = self.units()
        axes[0].set_ylabel(f"{unit_system(self.axis).force_name} [{units['total']}]")
        title = self.model_name
        if self.nrmse is not None and self.nrmse_friction is not None and rows == 2:  # as the report: like for like
            title += (f": NRMSE of the friction part against the record's friction {100 * self.nrmse_friction:.4g} % "
                      f"(the total with g(x): {100 * self.nrmse:.4g} %)")
        elif self.nrmse is not None:
            title += f": NRMSE of the total against the record's {self.measured_name} {100 * self.nrmse:.4g} %"
            if self.measured_name == "force":  # as the report says: the column holds mass a as well
                title += " (the inertial force included)"
        # The legend in a row above the panel, the title above it: neither covers the record.
        axes[0].set_title(title, fontsize=9, pad=LEGEND_PAD)
        legend_above(axes[0])
        if rows == 2:
            order = np.argsort(self.position)
            axes[1].plot(1e3 * self.position[order], self.position_force[order], color="C2", lw=1.0)
            axes[1].set_xlabel(f"position [m{units['position']}]")
            axes[1].set_ylabel(f"position force g(x) [{units['position_force']}]")
        return fig


def predict(model: FrictionModel, record: Columns | Dataset, *, model_source: str = "",
            axis: str = "linear") -> Prediction:
    """The model's friction, position force and total along a record.

    Parameters
    ----------
    model : FrictionModel
        Any registered model, with or without a position force.
    record : Columns or Dataset
        ``time`` [s] and ``position`` [m] (a :class:`~ident.data.dataset.Dataset`, from
        :func:`ident.data.load_record`, is read as its columns); ``velocity`` [m/s] is used when present (else
        the backward differences of the position, the mean velocity of each interval);
        ``friction`` [N] (friction without the position force, as a generated record holds it)
        is compared with the friction part and with the total, else ``force`` [N] with the
        total. The first sample is the model at rest set in motion at the first velocity.
    model_source : str
        The model file, for the report.
    axis : {"linear", "rotary"}
        Axis kind of the model and the record (units of the report, :mod:`ident.units`).

    Returns
    -------
    Prediction

    Raises
    ------
    InputError
        A ``model`` that is not a friction model (a model file's path: read it with
        :func:`ident.modelfile.read_model`), a ``record`` that is neither Columns nor a
        Dataset, a record without ``time`` or ``position``.

    Examples
    --------
    >>> from ident.models import CoulombViscous, PeriodicForce, PositionDependent
    >>> t = np.arange(0.0, 1.0, 1e-3)
    >>> model = PositionDependent(CoulombViscous(20.0, 50.0), PeriodicForce(0.004, (1,), (1.0,), (0.0,)))
    >>> rec = Columns(values={"time": t, "position": 0.01 * t, "force": 20.5 + np.sin(2 * np.pi * 2.5 * t)})
    >>> p = predict(model, rec)
    >>> round(p.nrmse, 9), p.compared, p.velocity_source, round(float(p.total[100]), 9)  # a quarter pitch in
    (0.0, 'total', 'position differences', 21.5)
    """
    if not isinstance(model, FrictionModel):
        hint = " (a model file's path: read_model(path).model)" if isinstance(model, (str, os.PathLike)) else ""
        raise InputError(f"predict: the 'model' parameter must be a friction model{hint}; "
                         f"got {type(model).__name__}")
    if isinstance(record, Dataset):
        record = Columns(values=record.columns(), source=record.source, meta=record.meta)
    if not isinstance(record, Columns):
        raise InputError(f"predict: the 'record' parameter must be Columns (load_prediction_record(path)) or a "
                         f"Dataset (load_record(path)); got {type(record).__name__}")
    values = record.values
    for key in ("time", "position"):
        if key not in values:
            raise InputError(f"{record.source or 'record'}: no column {key!r}; predict needs time and position")
    t = np.asarray(values["time"], dtype=float)
    x = np.asarray(values["position"], dtype=float)
    if "velocity" in values:
        v = np.asarray(values["velocity"], dtype=float)
        velocity_source = "velocity column"
    else:
        v = np.empty_like(x)
        v[1:] = np.diff(x) / np.diff(t)
        v[0] = v[1]
        velocity_source = "position differences"
    friction_model, g = split_position(model)
    # The first sample sets the model, at rest, in motion at v[0] (a step of zero length);
    # then sample j advances it over [t[j-1], t[j]] at v[j]: the driven record holds v[j]
    # on the interval that ends at sample j.
    kind, p, state = friction_model.kernel()
    first = kernels.STEPS[kind](p, state, float(v[0]), 0.0)
    driven = cast(Any, friction_model).simulate_velocity(t, np.append(v[1:], v[-1]), state=state)
    friction = np.asarray(driven.force, dtype=np.float64)
    friction[0] = first
    position_force = np.zeros_like(x) if g is None else np.asarray(g.force(x), dtype=float)
    total = friction + position_force
    measured_name = "friction" if "friction" in values else ("force" if "force" in values else None)
    measured = None if measured_name is None else np.asarray(values[measured_name], dtype=float)
    total_error = None if measured is None else nrmse(total, measured)
    friction_error = nrmse(friction, measured) if measured_name == "friction" and measured is not None else None
    name = str(model.MODEL) + ("" if g is None else f" + {g.KIND} position force")
    from ident.data.generators import is_generated

    generated = is_generated((record.meta or {}).get("comments") or [])
    return Prediction(t, x, v, friction, position_force, total, velocity_source, measured_name, measured,
                      total_error, friction_error, name, record.source, model_source, axis, generated)
