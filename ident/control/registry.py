"""Controller registry: every controller a user can run, by name, with its gains.

A pure table (no numpy: command help reads it): name -> the class (``module:Class``, imported
when needed), a one-line summary and the gains a user sets, each with its unit and meaning.
A new controller is a new module in ``ident.control`` with a frozen dataclass (``kernel()``,
``for_design(mass, damping, u_max, gains, name)`` and ``FASTEST_LOOP``, the gain that places its
fastest loop, for the sample-time rule) and one line here; ``ident validate``,
its gain table (:mod:`ident.validation.gains`) and the scenario builder read this table.

Examples
--------
>>> names()
('pid', 'smc', 'smc-pseudo', 'smc-sat', 'cascade', 'emps')
>>> CONTROLLERS["cascade"].gains
('bandwidth',)
>>> GAINS["kv"][0]
'cmd s/m'
>>> ADD_ONS["rc"].gains
('rc_gain', 'rc_lead')
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

from ident.errors import InputError


@dataclass(frozen=True)
class ControllerEntry:
    """One registered controller.

    Attributes
    ----------
    name : str
        Name on the command line and in loop files.
    target : str
        ``module:Class`` of its frozen dataclass.
    summary : str
        One line: what it is.
    gains : tuple of str
        Names of the gains it reads (rows of :data:`GAINS`).
    """

    name: str
    target: str
    summary: str
    gains: tuple[str, ...]


GAINS: dict[str, tuple[str, str, float]] = {
    "bandwidth": ("Hz", "closed-loop (PID) or position-loop (cascade) bandwidth the gains are placed at", 30.0),
    "lam": ("1/s", "SMC sliding-surface slope lambda, s = lambda e + de/dt", 300.0),
    "K": ("N", "SMC switching gain", 40.0),
    "delta": ("m/s", "pseudo-sliding constant, sw = s / (|s| + delta)", 2e-4),
    "phi": ("m/s", "boundary-layer width, sw = sat(s / phi)", 2e-4),
    "kp": ("1/s", "EMPS position gain: velocity demand per metre of error", 160.18),
    "kv": ("cmd s/m", "EMPS velocity gain: command per m/s of velocity error", 243.45),
    "rc_gain": ("N/m", "repetitive-control learning gain k_rc: force learnt per metre of error per period", 2e6),
    "rc_lead": ("samples", "repetitive-control phase lead: the error this many samples later in the last period",
                25.0),
}
"""Gains a user may set: name -> (unit, meaning, default)."""

CONTROLLERS: dict[str, ControllerEntry] = {
    entry.name: entry
    for entry in (
        ControllerEntry("pid", "ident.control.pid:PIDController", "PID with mass feedforward, triple-pole tuning",
                        ("bandwidth",)),
        ControllerEntry("smc", "ident.control.smc:SMCController", "sliding mode, ideal sign", ("lam", "K")),
        ControllerEntry("smc-pseudo", "ident.control.smc:SMCController", "sliding mode, s/(|s|+delta)",
                        ("lam", "K", "delta")),
        ControllerEntry("smc-sat", "ident.control.smc:SMCController", "sliding mode, boundary layer sat(s/phi)",
                        ("lam", "K", "phi")),
        ControllerEntry("cascade", "ident.control.cascade:CascadeController",
                        "position P / velocity PI cascade with velocity and acceleration feedforward",
                        ("bandwidth",)),
        ControllerEntry("emps", "ident.control.emps:EMPSController",
                        "EMPS law kp kv (r - y) - kv dq_f (D on the FIR-filtered position)", ("kp", "kv")),
    )
}
"""Registered controllers by name."""

ADD_ONS: dict[str, ControllerEntry] = {
    entry.name: entry
    for entry in (
        ControllerEntry("rc", "ident.control.repetitive:RepetitiveControl",
                        "repetitive control: a memory loop of one reference period with a robustness filter",
                        ("rc_gain", "rc_lead")),
    )
}
"""Add-ons any controller can carry (run label ``CTRL+NAME``), with the gains they read."""


def names() -> tuple[str, ...]:
    """Names of the registered controllers, in table order."""
    return tuple(CONTROLLERS)


def entry(name: str) -> ControllerEntry:
    """The registry entry of ``name``; InputError for an unknown controller.

    Examples
    --------
    >>> entry("lqr")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'controller' parameter must be one of pid, smc, ..., emps. Got 'lqr' instead.
    """
    try:
        return CONTROLLERS[name]
    except (KeyError, TypeError):
        raise InputError(
            f"The 'controller' parameter must be one of {', '.join(CONTROLLERS)}. Got {name!r} instead."
        ) from None


def controller_class(name: str) -> Any:
    """The class of controller ``name`` (imported on demand)."""
    module, _, cls = entry(name).target.partition(":")
    return getattr(importlib.import_module(module), cls)


def build(name: str, mass: float, damping: float, u_max: float, gains: dict[str, float]) -> Any:
    """Controller ``name`` designed on a mass plant with the given gains (missing gains: InputError).

    Parameters
    ----------
    name : str
        Registered controller name.
    mass, damping : float
        Design mass [kg] and damping [N s/m].
    u_max : float
        Output limit [N] (or command units).
    gains : dict
        Gain values by name (:data:`GAINS`).

    Examples
    --------
    >>> build("emps", 95.0, 0.0, 10.0, {"kp": 160.18, "kv": 243.45}).kv
    243.45
    """
    spec = entry(name)
    missing = [g for g in spec.gains if g not in gains]
    if missing:
        raise InputError(f"The '{missing[0]}' gain of controller {name!r} is missing ({GAINS[missing[0]][1]}).")
    return controller_class(name).for_design(mass, damping, u_max, {g: float(gains[g]) for g in spec.gains}, name)
