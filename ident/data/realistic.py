"""Records of a realistic linear-motor axis, simulated by a structure the fits do not assume.

The default generators (:mod:`ident.data.generators`) simulate the project's own GMS
model with the project's closed-loop engine, so a fit recovering their truth proves
little about a real machine. This module has its own simulator, of another structure,
with the artifacts a real drive record carries, each one switchable
(:meth:`RealisticAxis.without`):

``asymmetry``
    A direction-dependent Stribeck map: every parameter (``F_c``, ``F_s``, ``v_s``,
    ``delta``, ``sigma_2``) has its own value for ``v > 0`` and ``v < 0``. Switched off,
    both directions take the mean of the two.
``spread``
    Pre-sliding by a distributed Maxwell-slip of ``elements`` (160) elasto-plastic
    elements of equal weight whose break displacements are the quantiles of a log-normal
    distribution (median ``break_median`` 3 um, geometric spread ``break_spread`` 2; 0.45-20 um): a smooth
    virgin curve, not a few knots. Each element carries ``F_i = clip(F_i + k_i dx,
    -s_neg(|v|) / N, s_pos(|v|) / N)``: rate independent, with the Stribeck level of the
    current speed (no attraction dynamics). Switched off, 4 elements.
``cogging``
    A position force ``g(x) = sum_j A_j sin(2 pi x / p_j + phi_j)`` (2.4 N at 24 mm and
    0.9 N at 12 mm) acting on the axis.
``current-loop``
    The motor force follows the command through a first-order current loop of
    ``current_loop_hz`` (600 Hz) bandwidth, while the record logs the command.
``delay``
    The logged position is ``log_delay`` samples (1) late against the logged force.
``quantisation``
    The encoder quantum ``encoder_resolution`` (10 nm), seen by the controller and logged.
``noise``
    White noise of ``force_noise`` (0.1 N) on the logged force.
``drift``
    A slow force on the axis (cable carrier, thermal), a ``drift_amplitude`` (0.1 N) sine of
    period ``drift_period`` (30 s) whose phase is drawn from the record's seed.

The loop is the one of the default generators (a PID from
:meth:`~ident.control.pid.PIDController.from_bandwidth` with mass feedforward, at 1 kHz, on
the same references), integrated here by semi-implicit Euler with ``substeps`` steps a
sample; the current loop is integrated exactly over each step (zero-order hold command).
Randomness comes only from ``numpy.random.default_rng(seed)``.

Examples
--------
>>> axis = RealisticAxis()
>>> axis.F_c_pos, axis.F_c_neg, axis.cogging[0]
(22.4, 19.6, (2.4, 0.024, 0.6))
>>> axis.without("cogging", "drift").cogging, axis.without("asymmetry").F_c_neg
((), 21.0)
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.control.pid import PIDController, pid_step
from ident.data.dataset import Dataset
from ident.data.generators import (
    GENERATED_RECORD,
    HELD_OUT_PRESLIDING,
    Experiment,
    constant_velocity_reference,
    frf_reference,
    presliding_reference,
    seed_entries,
)
from ident.models.static import AsymmetricStribeck, Stribeck
from ident.simulation.engine import ClosedLoopResponse

KINDS = ("constant-velocity", "presliding", "presliding-heldout", "frf")
"""Record kinds of :func:`realistic_record`."""

ARTIFACTS = ("asymmetry", "spread", "cogging", "current-loop", "delay", "quantisation", "noise", "drift")
"""Names of the switchable artifacts (:meth:`RealisticAxis.without`)."""

SIDE_PARAMETERS = ("F_c", "F_s", "v_s", "delta", "sigma_2")


@dataclass(frozen=True)
class RealisticAxis:
    """Settings of the realistic axis: friction per direction, pre-sliding spread, artifacts.

    Parameters
    ----------
    mass : float
        Moving mass [kg].
    force_limit : float
        Command saturation [N].
    F_c_pos, F_c_neg : float
        Coulomb level for ``v > 0`` and ``v < 0`` [N] (magnitudes).
    F_s_pos, F_s_neg : float
        Static (break-away) level per direction [N].
    v_s_pos, v_s_neg : float
        Stribeck velocity per direction [m/s].
    delta_pos, delta_neg : float
        Stribeck shape exponent per direction [-].
    sigma_2_pos, sigma_2_neg : float
        Viscous coefficient per direction [N s/m].
    elements : int
        Number of pre-sliding (Maxwell-slip) elements, of equal weight [-].
    break_median : float
        Median break displacement of the elements (at the static level) [m].
    break_spread : float
        Geometric standard deviation of the log-normal break displacements [-] (> 1).
    cogging : tuple of (float, float, float)
        Position-force harmonics ``(amplitude [N], pitch [m], phase [rad])``:
        ``g(x) = sum A sin(2 pi x / pitch + phase)``; empty for none.
    current_loop_hz : float
        Bandwidth of the first-order current loop between command and motor force [Hz];
        0 for an ideal actuator (force = command).
    log_delay : int
        Samples by which the logged position lags the logged force [-].
    encoder_resolution : float
        Encoder quantum [m]; 0 for none.
    force_noise : float
        Standard deviation of the white noise on the logged force [N].
    drift_amplitude : float
        Amplitude of the slow disturbance force on the axis [N].
    drift_period : float
        Its period [s].
    drift_phase : float or None
        Its phase at t = 0 [rad]; None: drawn uniformly from the record's seed.
    sample_time : float
        Controller and logging sample time [s].
    substeps : int
        Integration steps per sample [-].
    bandwidth_hz : float
        PID closed-loop bandwidth [Hz].
    """

    mass: float = 22.0
    force_limit: float = 400.0
    F_c_pos: float = 22.4
    F_c_neg: float = 19.6
    F_s_pos: float = 27.9
    F_s_neg: float = 24.1
    v_s_pos: float = 2.6e-3
    v_s_neg: float = 1.8e-3
    delta_pos: float = 1.8
    delta_neg: float = 2.2
    sigma_2_pos: float = 46.0
    sigma_2_neg: float = 57.0
    elements: int = 160
    break_median: float = 3e-6
    break_spread: float = 2.0
    cogging: tuple[tuple[float, float, float], ...] = ((2.4, 0.024, 0.6), (0.9, 0.012, 2.3))
    current_loop_hz: float = 600.0
    log_delay: int = 1
    encoder_resolution: float = 1e-8
    force_noise: float = 0.1
    drift_amplitude: float = 0.1
    drift_period: float = 30.0
    drift_phase: float | None = None
    sample_time: float = 1e-3
    substeps: int = 2
    bandwidth_hz: float = 20.0

    def __post_init__(self) -> None:
        from ident.errors import InputError

        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "drift_phase" and value is None:
                continue
            if f.name == "cogging":
                for harmonic in value:
                    if len(harmonic) != 3 or not all(math.isfinite(float(h)) for h in harmonic) or harmonic[1] <= 0:
                        raise InputError("The 'cogging' parameter must hold (amplitude, pitch > 0, phase) "
                                         f"triples. Got {harmonic!r} instead.")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(f"The '{f.name}' parameter must be a finite number. Got {value!r} instead.")
        positive = ("mass", "sample_time", "break_median", "drift_period", "bandwidth_hz",
                    *(p + s for p in ("F_c", "F_s", "v_s", "delta") for s in ("_pos", "_neg")))
        for name in positive:
            if getattr(self, name) <= 0:
                raise InputError(f"The '{name}' parameter must be > 0. Got {getattr(self, name)!r} instead.")
        for name in ("elements", "substeps"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 1:
                raise InputError(f"The '{name}' parameter must be an int >= 1. Got {getattr(self, name)!r} instead.")
        if not isinstance(self.log_delay, int) or self.log_delay < 0:
            raise InputError(f"The 'log_delay' parameter must be an int >= 0. Got {self.log_delay!r} instead.")
        if self.break_spread <= 1:
            raise InputError(f"The 'break_spread' parameter must be > 1. Got {self.break_spread!r} instead.")
        for name in ("current_loop_hz", "encoder_resolution", "force_noise", "drift_amplitude",
                     "sigma_2_pos", "sigma_2_neg"):
            if getattr(self, name) < 0:
                raise InputError(f"The '{name}' parameter must be >= 0. Got {getattr(self, name)!r} instead.")

    def without(self, *artifacts: str) -> RealisticAxis:
        """The same axis with the named artifacts (of :data:`ARTIFACTS`) switched off.

        Examples
        --------
        >>> RealisticAxis().without("current-loop", "delay").current_loop_hz
        0.0
        >>> RealisticAxis().without("gravity")  # doctest: +NORMALIZE_WHITESPACE
        Traceback (most recent call last):
        ...
        ident.errors.InputError: The 'artifacts' parameter must name artifacts among asymmetry, spread,
            cogging, current-loop, delay, quantisation, noise, drift. Got 'gravity' instead.
        """
        from ident.errors import InputError

        changes: dict[str, Any] = {}
        for name in artifacts:
            if name not in ARTIFACTS:
                raise InputError(f"The 'artifacts' parameter must name artifacts among {', '.join(ARTIFACTS)}. "
                                 f"Got {name!r} instead.")
            if name == "asymmetry":
                for p in SIDE_PARAMETERS:
                    mean = round(0.5 * (getattr(self, p + "_pos") + getattr(self, p + "_neg")), 12)
                    changes[p + "_pos"] = changes[p + "_neg"] = mean
            elif name == "spread":
                changes["elements"] = 4
            elif name == "cogging":
                changes["cogging"] = ()
            elif name == "current-loop":
                changes["current_loop_hz"] = 0.0
            elif name == "delay":
                changes["log_delay"] = 0
            elif name == "quantisation":
                changes["encoder_resolution"] = 0.0
            elif name == "noise":
                changes["force_noise"] = 0.0
            elif name == "drift":
                changes["drift_amplitude"] = 0.0
        return replace(self, **changes)

    @property
    def symmetric(self) -> bool:
        """Whether both directions have the same friction parameters."""
        return all(getattr(self, p + "_pos") == getattr(self, p + "_neg") for p in SIDE_PARAMETERS)

    def side(self, suffix: str) -> Stribeck:
        """The Stribeck map of one direction (``"_pos"`` or ``"_neg"``), magnitudes."""
        return Stribeck(**{p: float(getattr(self, p + suffix)) for p in SIDE_PARAMETERS})

    def static_map(self) -> Stribeck | AsymmetricStribeck:
        """The true static friction map (a :class:`Stribeck` when both directions agree).

        Examples
        --------
        >>> RealisticAxis().static_map().force([0.1, -0.1]).round(2)
        array([ 27. , -25.3])
        """
        if self.symmetric:
            return self.side("_pos")
        return AsymmetricStribeck(self.side("_pos"), self.side("_neg"))

    def break_displacements(self) -> NDArray[np.float64]:
        """Break displacement of each element at the static level [m]: log-normal quantiles.

        Examples
        --------
        >>> d = RealisticAxis(elements=3).break_displacements()
        >>> (d * 1e6).round(2).tolist()
        [1.53, 3.0, 5.87]
        """
        from scipy.special import ndtri

        q = (np.arange(self.elements) + 0.5) / self.elements
        return self.break_median * self.break_spread ** ndtri(q)

    def stiffnesses(self) -> NDArray[np.float64]:
        """Element stiffnesses [N/m]: weight ``1 / N`` of the mean static level over the break displacement."""
        mean_static = 0.5 * (self.F_s_pos + self.F_s_neg)
        return mean_static / self.elements / self.break_displacements()

    def position_force(self, x: ArrayLike) -> NDArray[np.float64]:
        """Cogging force ``g(x)`` [N] at positions ``x`` [m].

        Examples
        --------
        >>> float(RealisticAxis(cogging=((2.0, 0.01, 0.0),)).position_force(0.0025))
        2.0
        """
        x = np.asarray(x, dtype=float)
        g = np.zeros_like(x)
        for amplitude, pitch, phase in self.cogging:
            g = g + amplitude * np.sin(2 * np.pi * x / pitch + phase)
        return g

    def truth_sections(self, axis: str = "linear") -> dict[str, Any]:
        """Truth-file sections beyond the static map: position force, drive, pre-sliding, drift, axis settings.

        Parameters
        ----------
        axis : {"linear", "rotary"}
            Axis kind the units and words are named for (:mod:`ident.units`: N, m, force; N m,
            rad, torque on a joint); the numbers are the same.

        Examples
        --------
        >>> joint = RealisticAxis().truth_sections("rotary")
        >>> joint["position_force"]["harmonics"][0]["units"], joint["drift"]["form"]
        ({'amplitude': 'N m', 'pitch': 'rad', 'phase': 'rad'}, 'd(t) = amplitude sin(2 pi t / period + phase) [N m] \
on the joint')
        """
        from ident.units import unit_system

        u = unit_system(axis)
        tau = 1.0 / (2 * np.pi * self.current_loop_hz) if self.current_loop_hz > 0 else 0.0
        if axis == "linear":
            balance, where = "m a = F_motor - F - g(x)", "axis"
            note = ("force = command (logged); the motor force follows it through a first-order lag of "
                    "actuator_time_constant [s]; the logged position is position_delay [s] late")
        else:
            balance, where = "inertia (angular acceleration) = tau_motor - F - g(x)", "joint"
            note = ("torque = command (logged); the motor torque follows it through a first-order lag of "
                    "actuator_time_constant [s]; the logged angle is position_delay [s] late")
        return {
            "position_force": {
                "kind": "periodic",
                "form": f"g(x) = sum_j amplitude_j sin(2 pi x / pitch_j + phase_j); {balance}",
                "harmonics": [{"amplitude": a, "pitch": p, "phase": ph,
                               "units": {"amplitude": u.force, "pitch": u.position, "phase": "rad"}}
                              for a, p, ph in self.cogging],
            },
            "drive": {
                "current_loop_hz": self.current_loop_hz,
                "actuator_time_constant": tau,
                "position_delay": self.log_delay * self.sample_time,
                "position_delay_samples": self.log_delay,
                "note": note,
            },
            "presliding": {
                "law": "distributed Maxwell-slip: F_i = clip(F_i + k_i dx, -s_neg(|v|) / N, s_pos(|v|) / N)",
                "elements": self.elements,
                "k": self.stiffnesses().tolist(),
                "break_displacement": self.break_displacements().tolist(),
                "contact_stiffness": float(self.stiffnesses().sum()),
            },
            "drift": {"amplitude": self.drift_amplitude, "period": self.drift_period, "phase": self.drift_phase,
                      "form": f"d(t) = amplitude sin(2 pi t / period + phase) [{u.force}] on the {where}"},
            "axis": {k: (list(map(list, v)) if k == "cogging" else v) for k, v in asdict(self).items()},
        }




AXIS_KIND_NOTE = ("generator.axis_kind names the simulated axis (realistic); the units are named by the file's "
                  "top-level axis_kind (rotary: rad, N m, kg m^2; absent: a linear axis in m, N, kg)")
"""The truth file's ``generator.note``: the two meanings of ``axis_kind`` in one file."""


def _level(v_abs: float, F_c: float, F_s: float, v_s: float, delta: float) -> float:
    return F_c + (F_s - F_c) * math.exp(-((v_abs / v_s) ** delta))


def simulate_axis(
    axis: RealisticAxis,
    reference_velocity: NDArray[np.float64],
    external_force: NDArray[np.float64] | None = None,
) -> dict[str, NDArray[np.float64]]:
    """Closed-loop run of the realistic axis along a reference velocity [m/s] (starting at 0).

    Parameters
    ----------
    axis : RealisticAxis
        The axis.
    reference_velocity : ndarray
        Reference velocity per sample [m/s]; the position reference is its trapezoidal integral.
    external_force : ndarray, optional
        Force added to the command [N] (the multisine of an FRF run).

    Returns
    -------
    dict
        Per sample: ``t``, ``reference``, ``reference_velocity``, ``position`` (true),
        ``encoder`` (quantised, what the controller sees), ``velocity``, ``command``
        (PID + external force, what a drive logs), ``actuator_force`` (the force acting,
        at the sample's start), ``friction``, ``position_force``, ``drift_force``.

    Examples
    --------
    >>> out = simulate_axis(RealisticAxis(), np.full(500, 1e-2))
    >>> bool(abs(out["velocity"][-1] - 1e-2) < 1e-3), bool(out["friction"][-1] > 22)
    (True, True)
    """
    Ts = axis.sample_time
    n = len(reference_velocity)
    vr = np.asarray(reference_velocity, dtype=float)
    r = np.concatenate([[0.0], np.cumsum(0.5 * (vr[1:] + vr[:-1]) * Ts)])
    ar = np.gradient(vr, Ts)
    u_ext = np.zeros(n) if external_force is None else np.asarray(external_force, dtype=float)
    pid = PIDController.from_bandwidth(axis.mass, axis.bandwidth_hz, 0.0, u_max=axis.force_limit)
    _, c, cs = pid.kernel()
    h = Ts / axis.substeps
    lag = math.exp(-h * 2 * math.pi * axis.current_loop_hz) if axis.current_loop_hz > 0 else 0.0
    k = axis.stiffnesses()
    weight = 1.0 / axis.elements
    pos = tuple(float(getattr(axis, p + "_pos")) for p in SIDE_PARAMETERS)
    neg = tuple(float(getattr(axis, p + "_neg")) for p in SIDE_PARAMETERS)
    cog = [(a, 2 * math.pi / p, ph) for a, p, ph in axis.cogging]
    drift_w = 2 * math.pi / axis.drift_period
    drift_phase = axis.drift_phase or 0.0
    q = axis.encoder_resolution
    inv_m = 1.0 / axis.mass
    F = np.zeros(axis.elements)
    step = np.empty(axis.elements)
    names = ("position", "encoder", "velocity", "command", "actuator_force", "friction", "position_force",
             "drift_force")
    out = {name: np.empty(n) for name in names}
    x = v = f_act = 0.0
    friction = 0.0
    clip, add, multiply = np.clip, np.add, np.multiply
    k_min = float(k.min())
    sliding, bound = 0, 0.0  # +-1 while every element slips at its bound `bound` [N]
    for i in range(n):
        y = round(x / q) * q if q > 0 else x
        u = pid_step(c, cs, float(r[i]), float(vr[i]), float(ar[i]), y, 0.0, Ts) + float(u_ext[i])
        t0 = i * Ts
        g = 0.0
        for a, w, ph in cog:
            g += a * math.sin(w * x + ph)
        d = axis.drift_amplitude * math.sin(drift_w * t0 + drift_phase)
        out["position"][i], out["encoder"][i], out["velocity"][i] = x, y, v
        out["command"][i], out["position_force"][i], out["drift_force"][i] = u, g, d
        out["actuator_force"][i] = f_act if axis.current_loop_hz > 0 else u
        out["friction"][i] = friction
        for j in range(axis.substeps):
            f_act = u + (f_act - u) * lag
            if j:
                g = 0.0
                for a, w, ph in cog:
                    g += a * math.sin(w * x + ph)
                d = axis.drift_amplitude * math.sin(drift_w * (t0 + j * h) + drift_phase)
            v_new = v + h * inv_m * (f_act - friction - g - d)
            dx = v_new * h
            speed = abs(v_new)
            up, lo = weight * _level(speed, *pos[:4]), -weight * _level(speed, *neg[:4])
            if sliding and dx * sliding > 0 and k_min * abs(dx) >= abs((up if sliding > 0 else lo) - bound):
                # Every element slips at its bound and stays there: F_i = bound, exactly
                # what the update below gives (no element's step falls short of the change).
                bound = up if sliding > 0 else lo
            else:
                if sliding:
                    F.fill(bound)
                    sliding = 0
                add(F, multiply(k, dx, out=step), out=F)
                clip(F, lo, up, out=F)
                if i % 8 == 0 and dx != 0.0:
                    edge = up if dx > 0 else lo
                    if float(np.min(F) if dx > 0 else np.max(F)) == edge:
                        sliding, bound = (1 if dx > 0 else -1), edge
            v = v_new
            x += dx
            total = bound * axis.elements if sliding else float(add.reduce(F))
            friction = total + (pos[4] if v >= 0 else neg[4]) * v
    out["t"] = np.arange(n, dtype=float) * Ts
    out["reference"] = r
    out["reference_velocity"] = vr
    return out


def realistic_units_comment(artifacts: tuple[str, ...] = ()) -> str:
    """The units line of a realistic record's CSV, naming the artifacts that are on.

    Examples
    --------
    >>> realistic_units_comment(("quantisation", "delay", "noise", "current-loop", "cogging"))
    'units: time s, position m (encoder), force N (the force command), reference m, friction N (true friction)'
    """
    position = ", ".join(["encoder", *(["quantised"] if "quantisation" not in artifacts else []),
                          *(["logged one sample late"] if "delay" not in artifacts else [])])
    force = "the force command" + (" with noise" if "noise" not in artifacts else "")
    if "current-loop" not in artifacts:
        force += "; the motor force follows it through the current loop"
    friction = "true friction" + (", without the position force" if "cogging" not in artifacts else "")
    return f"units: time s, position m ({position}), force N ({force}), reference m, friction N ({friction})"


def realistic_header(what: str, seed: int, artifacts: tuple[str, ...] = ()) -> list[str]:
    """The CSV header lines of a record of the realistic axis: what it is, its seed and the artifacts
    switched off, its units (:func:`realistic_units_comment`).

    Examples
    --------
    >>> realistic_header("frf", 2, ("cogging", "drift"))[0]
    'friction-ident generated record of the realistic axis, without cogging, drift: frf, seed 2'
    """
    off = f", without {', '.join(artifacts)}" if artifacts else ""
    return [f"{GENERATED_RECORD} of the realistic axis{off}: {what}, seed {seed}", realistic_units_comment(artifacts)]


def realistic_record(kind: str, axis: RealisticAxis = RealisticAxis(), seed: int = 0) -> Experiment:
    """A record of the realistic axis: the default generators' reference, run on this simulator.

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`: ``constant-velocity`` (plateaus for the static map),
        ``presliding`` (nested reversals, then gross sliding), ``presliding-heldout`` (other
        reversals, for validation only; noise drawn with ``seed + 1000``), ``frf`` (a
        multisine on a one-way move; phases drawn with ``seed + 1``).
    axis : RealisticAxis
        The axis and its artifacts.
    seed : int
        Seed of the force noise (and the multisine phases), >= 0.

    Returns
    -------
    Experiment
        The logged record (``position`` from the encoder, ``log_delay`` samples late;
        ``force`` the command plus noise; ``reference``; ``friction`` the true friction
        without the position force), its truth document (the static map per direction in
        model-file form, plus ``position_force``, ``drive``, ``presliding``, ``drift`` and
        ``axis`` sections) and the true signals (``signals``: ``position_force``,
        ``drift_force``, ``command``, ``actuator_force``).

    Raises
    ------
    InputError
        An unknown kind or a negative seed.

    Examples
    --------
    >>> exp = realistic_record("frf", RealisticAxis().without("noise"))
    >>> exp.truth["parameters"]["F_c_neg"]["value"], exp.truth["drive"]["position_delay_samples"]
    (19.6, 1)
    >>> realistic_record("circle")  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'kind' parameter must be one of constant-velocity, presliding,
        presliding-heldout, frf. Got 'circle' instead.
    """
    from ident.errors import InputError

    if kind not in KINDS:
        raise InputError(f"The 'kind' parameter must be one of {', '.join(KINDS)}. Got {kind!r} instead.")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"The 'seed' parameter must be an int >= 0. Got {seed!r} instead.")
    if not isinstance(axis, RealisticAxis):
        raise InputError(f"The 'axis' parameter must be a RealisticAxis. Got {type(axis).__name__} instead.")
    Ts = axis.sample_time
    external = None
    noise_seed = seed
    if kind == "constant-velocity":
        vr, extra = constant_velocity_reference(Ts)
    elif kind == "presliding":
        vr, extra = presliding_reference(Ts)
    elif kind == "presliding-heldout":
        vr, extra = presliding_reference(Ts, **HELD_OUT_PRESLIDING)
        noise_seed = seed + 1000
    else:
        vr, external, extra = frf_reference(Ts, seed)
    return realistic_run(axis, vr, seed, external, kind, extra, noise_seed=noise_seed)


def realistic_run(
    axis: RealisticAxis,
    reference_velocity: NDArray[np.float64],
    seed: int = 0,
    external_force: NDArray[np.float64] | None = None,
    name: str = "custom",
    extra: dict[str, Any] | None = None,
    *,
    noise_seed: int | None = None,
) -> Experiment:
    """A record of the realistic axis along any reference velocity (see :func:`realistic_record`).

    Parameters
    ----------
    axis : RealisticAxis
        The axis.
    reference_velocity : ndarray
        Reference velocity per sample [m/s], from rest.
    seed : int
        Seed recorded in the truth; the noise and the drift phase are drawn with ``noise_seed``.
    external_force : ndarray, optional
        Force added to the command [N].
    name : str
        Experiment name.
    extra : dict, optional
        Further ``generator`` notes for the truth document.
    noise_seed : int, optional
        Seed of the force noise and drift phase (default ``seed``).

    Examples
    --------
    >>> exp = realistic_run(RealisticAxis(), np.full(300, 0.01), seed=2)
    >>> exp.name, exp.dataset.n_samples, exp.truth["generator"]["seed"]
    ('custom', 300, 2)
    """
    rng = np.random.default_rng(seed if noise_seed is None else noise_seed)
    if axis.drift_phase is None:
        axis = replace(axis, drift_phase=round(float(rng.uniform(0.0, 2 * np.pi)), 6))
    sim = simulate_axis(axis, reference_velocity, external_force)
    n = len(sim["t"])
    force = sim["command"] + axis.force_noise * rng.standard_normal(n)
    encoder = sim["encoder"]
    d = min(axis.log_delay, n)
    logged = np.concatenate([np.full(d, encoder[0]), encoder[:n - d]]) if d else encoder.copy()
    label = f"realistic-{name}"
    dataset = Dataset(time=sim["t"], position=logged, force=force, reference=sim["reference"],
                      friction=sim["friction"], source=f"generated:{label}",
                      meta={"experiment": label, "seed": seed})
    response = ClosedLoopResponse(
        t=sim["t"], reference=sim["reference"], reference_velocity=sim["reference_velocity"],
        position=sim["position"], measured_position=encoder, velocity=sim["velocity"],
        motor_force=sim["actuator_force"], friction=sim["friction"])
    generator = {"experiment": name, "axis_kind": "realistic", "note": AXIS_KIND_NOTE, **seed_entries(seed, noise_seed),
                 **(extra or {})}
    from ident.modelfile import model_to_dict

    truth = model_to_dict(
        axis.static_map(),
        plant={"mass": axis.mass, "damping": 0.0, "force_limit": axis.force_limit},
        fit={"source": f"ident generate {name} --axis realistic (seed {seed}): true parameters of the "
                       "realistic axis (static map per direction; the other parts in their own sections)"},
        extra={"generator": generator, **axis.truth_sections()},
    )
    signals = {key: sim[key] for key in ("position_force", "drift_force", "command", "actuator_force")}
    return Experiment(name=name, dataset=dataset, truth=truth, response=response, signals=signals,
                      sections=axis.truth_sections)
