"""Replay a measured experiment: simulate its closed loop with a model and compare.

The model file gives the plant (mass, friction of any registered model, offset, damping),
the loop file the controller and its loop (:mod:`ident.data.loop`); the loop is simulated
on the measured reference (:func:`ident.simulation.replay.simulate_loop`) and the simulated
position, velocity, acceleration and force are compared with the measured ones:
relative error ``100 ||y - y_sim|| / ||y||`` [%] and NRMSE ``||y - y_sim|| / ||y - mean(y)||``
[-] over the samples the loop file names.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ident.data.loop import loop_axis, loop_record, measured_signals, read_loop, simulate_record, with_overrides
from ident.errors import InputError
from ident.kernels.friction import STATIC
from ident.modelfile import ModelFile, read_model
from ident.models.plant import AxisPlant
from ident.models.position import at_position
from ident.units import axis_entry, check_same_axis

SIGNALS = ("position", "velocity", "acceleration", "force")
UNITS = {"position": "m", "velocity": "m/s", "acceleration": "m/s^2", "force": "N"}
"""Linear SI unit of each signal; a rotary axis' are rendered from them (:func:`ident.units.render_unit`)."""


@dataclass(frozen=True)
class ReplayResult:
    """Measured against simulated signals of one replay.

    Attributes
    ----------
    t : ndarray
        Record time [s].
    measured, simulated : dict of ndarray
        ``position`` [m], ``velocity`` [m/s], ``acceleration`` [m/s^2], ``force`` [N].
    first : int
        First sample of the error norms (0-based).
    relative_error_pct : dict
        ``100 ||y - y_sim|| / ||y||`` per signal [%].
    nrmse : dict
        ``||y - y_sim|| / ||y - mean(y)||`` per signal [-].
    substeps : int
        Plant steps per controller sample.
    integrator : str
        Plant step (``exact`` or a fixed-step Runge-Kutta method named by the loop file).
    source : dict
        Record, model and loop files.
    axis : str
        Axis kind of the model file (:mod:`ident.units`): a rotary axis' signals are an angle
        [rad], its rates and a torque [N m], named so in the report, the metrics and the figure.
    """

    t: NDArray[np.float64]
    measured: dict[str, NDArray[np.float64]]
    simulated: dict[str, NDArray[np.float64]]
    first: int
    relative_error_pct: dict[str, float]
    nrmse: dict[str, float]
    substeps: int
    source: dict[str, str]
    integrator: str = "exact"
    axis: str = "linear"

    @property
    def _width(self) -> int:
        return 14 if self.axis == "linear" else 24

    def units(self) -> dict[str, str]:
        """Unit of each signal on this axis kind."""
        from ident.units import render_unit

        return {name: render_unit(unit, self.axis) for name, unit in UNITS.items()}

    def report(self) -> str:
        """Relative errors and NRMSE, one line per signal."""
        lines = [f"replay of {self.source.get('record', '?')} (model {self.source.get('model', '?')}, "
                 f"loop {self.source.get('loop', '?')}; samples {self.first + 1}..{len(self.t)} of {len(self.t)}, "
                 f"{self.substeps} {self.integrator} plant steps per sample)",
                 f"{'signal':<{self._width}}{'rel. error [%]':>16}{'NRMSE [-]':>12}"]
        if self.axis != "linear":
            from ident.units import axis_line

            lines.insert(1, str(axis_line(self.axis)))
        units = self.units()
        for name in SIGNALS:
            label = name if self.axis == "linear" else f"{self._said(name)} [{units[name]}]"
            lines.append(f"{label:<{self._width}}{self.relative_error_pct[name]:>16.6g}{self.nrmse[name]:>12.4g}")
        return "\n".join(lines)

    def _said(self, name: str) -> str:
        """A signal's name in texts: the force is a torque on a rotary axis (the keys stay the contract's)."""
        from ident.units import unit_system

        return unit_system(self.axis).force_name if name == "force" else name

    def to_dict(self) -> dict[str, Any]:
        """The metrics (``relative_error_pct``, ``nrmse``) and where they come from."""
        return {"relative_error_pct": dict(self.relative_error_pct), "nrmse": dict(self.nrmse),
                "samples": [self.first, len(self.t)], "substeps": self.substeps, "integrator": self.integrator,
                "source": dict(self.source), "units": self.units(),
                **axis_entry(self.axis)}

    def plot(self, ax: Any = None) -> Any:
        """Measured and simulated signals, one panel per signal (``ax``: a sequence of 4 axes)."""
        from pathlib import Path

        from ident.plotting import axes_figure, new_figure, plot_columns

        fig, grid = (new_figure(4, 1, size=(9, 8), sharex=True) if ax is None
                     else axes_figure(ax, need=4, panels="position, velocity, acceleration, force"))
        axes = list(grid[:, 0])
        units = self.units()
        for a, name in zip(axes, SIGNALS):
            # Through each pixel column's extremes; the measured line wider, so that it shows beside the simulated.
            plot_columns(a, self.t, self.measured[name], lw=1.6, color="0.6", label="measured")
            plot_columns(a, self.t, self.simulated[name], lw=0.8, ls="--", color="C3", label="simulated")
            if self.first > 0:  # the samples the errors leave out (the loop file's errors_from_sample)
                a.axvspan(float(self.t[0]), float(self.t[self.first]), color="0.9", zorder=0,
                          label="not compared" if a is axes[0] else None)
            a.set_ylabel(f"{self._said(name)} [{units[name]}]")
            a.set_title(f"{self._said(name)}: relative error {self.relative_error_pct[name]:.4g} %, NRMSE "
                        f"{self.nrmse[name]:.3g}", fontsize=9)
        axes[0].legend(loc="best", fontsize=8)
        axes[-1].set_xlabel("time [s]")
        if ax is None:
            names = {key: Path(value).name for key, value in self.source.items()}
            fig.suptitle(f"replay of {names.get('record', 'the record')} with {names.get('model', 'the model')} "
                         f"in the loop of {names.get('loop', 'its loop file')}", fontsize=10)
        return fig


def _plant(mf: ModelFile, where: str) -> tuple[AxisPlant, float]:
    if mf.model is None:
        raise InputError(f"{where}: a plant file has no friction model; give a friction model file with 'mass'")
    mass = mf.plant_value("mass")
    if mass is None or not mass > 0:
        from ident.units import unit_system

        raise InputError(f"{where}: the model file must carry a positive 'mass' [{unit_system(mf.axis).mass}] for a "
                         "replay (a fit-static model of the inverse-dynamics route has one, as --estimate-mass, or "
                         "estimate_mass=True in Python, gives)")
    damping = mf.plant_value("damping") or 0.0
    offset = mf.plant_value("offset") or 0.0
    return AxisPlant(mass=mass, damping=damping, friction=mf.model, force_limit=math.inf), offset


def _errors(measured: NDArray[np.float64], simulated: NDArray[np.float64]) -> tuple[float, float]:
    diff = float(np.linalg.norm(measured - simulated))
    norm = float(np.linalg.norm(measured))
    spread = float(np.linalg.norm(measured - measured.mean()))
    return (100.0 * diff / norm if norm > 0 else math.inf), (diff / spread if spread > 0 else math.inf)


def replay(record: str | os.PathLike, model: str | os.PathLike, loop: str | os.PathLike,
           substeps: int | None = None, backend: str = "auto", columns: Mapping[str, str] | None = None,
           force_gain: float | None = None, axis: str | None = None, integrator: str | None = None) -> ReplayResult:
    """Simulate a measured experiment in its loop with a model and compare with the measurement.

    Parameters
    ----------
    record : path
        Record (MAT or CSV) with the loop file's columns.
    model : path
        Model file: friction model with ``mass`` [kg], optionally ``offset`` [N] and ``damping`` [N s/m].
    loop : path
        Loop file (:mod:`ident.data.loop`).
    substeps : int, optional
        Plant steps per controller sample (exact steps for static maps, unless the loop file
        names another ``integrator``); default: the loop file's ``integrator.steps``, else 10.
    backend : {"auto", "python", "c"}
        Engine backend.
    columns : mapping, optional
        Record columns of some of ``time``, ``reference``, ``position``, ``command`` in place of
        the loop file's (:func:`ident.data.loop.with_overrides`).
    force_gain : float, optional
        Drive gain [N/cmd] in place of the loop file's.
    axis : {"linear", "rotary"}, optional
        Axis kind of the record; None: the loop file's (:func:`ident.data.loop.loop_axis`).
    integrator : str, optional
        The plant's integrator in place of the loop file's: ``exact`` (any model: static maps
        stepped exactly, a model with a state by its own step) or a Runge-Kutta method of
        :data:`~ident.simulation.replay.INTEGRATORS` (static maps only).

    Returns
    -------
    ReplayResult

    Raises
    ------
    InputError
        A bad loop or model file, a record without the loop file's columns, and a model file
        of the other axis kind than the record: the record's kind is the loop file's
        (:func:`ident.data.loop.loop_axis`: rotary for columns named in rad or a drive gain in
        ``N m/V``, else linear).
    """
    if substeps is not None and (isinstance(substeps, bool) or not isinstance(substeps, int)
                                 or not 1 <= substeps <= 10000):
        raise InputError(f"The 'substeps' parameter must be an int in [1, 10000]. Got {substeps!r} instead.")
    from ident.simulation.replay import INTEGRATORS

    if integrator is not None and integrator not in INTEGRATORS:
        raise InputError(f"The 'integrator' parameter must be one of {', '.join(INTEGRATORS)}. Got {integrator!r} "
                         "instead.")
    spec = with_overrides(read_loop(loop), columns, force_gain)
    if integrator is not None:
        spec = replace(spec, integrator=integrator)
    mf = read_model(model)
    check_same_axis(mf.axis, loop_axis(spec, axis), str(model), str(record))
    plant, offset = _plant(mf, str(model))
    if substeps is None:
        substeps = spec.integrator_steps or 10
    if spec.integrator != "exact" and at_position(plant.friction, 0.0).kernel()[0] != STATIC:
        where = f"{loop}: the loop file's integrator" if integrator is None else "the integrator"
        raise InputError(f"{where} {spec.integrator!r} needs a static friction map; the model file's "
                         f"{mf.document.get('model')!r} has a state or a position force: replay it with the integrator "
                         "'exact' (--integrator exact)")
    rec = loop_record(record, spec)
    sim = simulate_record(rec, spec, plant, offset, substeps, backend)
    measured = measured_signals(rec, spec)
    simulated = {"position": sim.position, "velocity": sim.velocity, "acceleration": sim.acceleration,
                 "force": sim.force}
    first = spec.errors_from_sample
    rel, nr = {}, {}
    for name in SIGNALS:
        rel[name], nr[name] = _errors(measured[name][first:], simulated[name][first:])
    return ReplayResult(t=rec.t, measured=measured, simulated=simulated, first=first, relative_error_pct=rel,
                        nrmse=nr, substeps=substeps, integrator=spec.integrator,
                        source={"record": str(record), "model": str(model), "loop": str(loop)}, axis=mf.axis)
