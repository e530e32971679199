"""Experiment generators: identification records of a simulated axis with known truth.

Every record is produced by the closed-loop engine (:mod:`ident.simulation.engine`): a
PID with acceleration feedforward follows a position reference on the default
illustrative axis (:func:`ident.models.default_axis`), and the record holds what a drive
would measure: encoder position (quantised), motor force (with noise), the reference,
and the true friction (a ground-truth column only simulated data can have).

Three experiments:

* :func:`generate_constant_velocity`: plateaus of constant velocity in both directions,
  log-spaced from well below the Stribeck velocity to the top speed (friction map).
* :func:`generate_presliding`: nested reversals inside the pre-sliding range (virgin curve
  and hysteresis), then a gross-sliding segment through the Stribeck region.
* :func:`generate_frf`: a periodic multisine force riding on a constant-velocity move, so
  the axis never reverses and friction does not bias the plant's FRF.

Randomness (force noise, multisine phases) comes only from ``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, TypedDict

import numpy as np
from numpy.typing import NDArray

from ident.control.pid import PIDController
from ident.data.dataset import Dataset
from ident.errors import InputError
from ident.models.plant import AxisPlant, default_axis
from ident.models.position import position_force_of
from ident.simulation.engine import ClosedLoopResponse, simulate_closed_loop

EXPERIMENTS = ("constant-velocity", "presliding", "presliding-heldout", "frf")

GENERATED_RECORD = "friction-ident generated record"
"""The first words of a generated record's CSV header (:func:`is_generated` reads them back)."""


def record_header(what: str, seed: int) -> list[str]:
    """The CSV header lines of a record of the default axis: what it is, its seed, its units.

    Examples
    --------
    >>> record_header("frf", 0)[0]
    'friction-ident generated record: frf, seed 0'
    """
    return [f"{GENERATED_RECORD}: {what}, seed {seed}",
            "units: time s, position m (encoder, quantised), force N (motor force with noise), reference m, "
            "friction N (true friction)"]


def is_generated(comments: Sequence[str]) -> bool:
    """Whether a record's header lines (``#`` or not) say that ``ident generate`` made it: its
    ``friction`` column is then the true friction, without noise.

    Examples
    --------
    >>> is_generated(record_header("frf", 0)), is_generated(["a logger's export"])
    (True, False)
    """
    return any(str(line).lstrip("# ").startswith(GENERATED_RECORD) for line in comments)


@dataclass(frozen=True)
class MeasurementSetup:
    """How the simulated drive is controlled and measured.

    Parameters
    ----------
    sample_time : float
        Controller and recording sample time [s].
    substeps : int
        Plant integration steps per sample.
    encoder_resolution : float
        Encoder quantum [m].
    force_noise : float
        Standard deviation of the white noise on the recorded motor force [N].
    bandwidth_hz : float
        Closed-loop bandwidth of the PID tuning [Hz].
    """

    sample_time: float = 1e-3
    substeps: int = 10
    encoder_resolution: float = 5e-9
    force_noise: float = 0.05
    bandwidth_hz: float = 20.0


@dataclass(frozen=True)
class Experiment:
    """A generated record and its truth.

    Attributes
    ----------
    name : str
        Experiment name (``constant-velocity``, ``presliding``, ``frf``).
    dataset : Dataset
        The record as a drive would measure it (plus the true friction column).
    truth : dict
        Model-file document of the true friction and plant, with a ``generator`` section.
    response : ClosedLoopResponse
        The noise-free simulated signals.
    signals : dict
        Further true signals by name, one value per sample (the realistic axis of
        :mod:`ident.data.realistic` adds ``position_force`` [N], ``drift_force`` [N],
        ``command`` [N] and ``actuator_force`` [N]); empty for the default generators.
    sections : callable or None
        ``sections(axis)``: the truth's further sections named for an axis kind (the realistic
        axis' position force, drive, drift: :meth:`ident.data.realistic.RealisticAxis.truth_sections`),
        which :meth:`on_axis` puts in the truth; None for the default generators.
    """

    name: str
    dataset: Dataset
    truth: dict[str, Any]
    response: ClosedLoopResponse = field(repr=False)
    signals: dict[str, NDArray[np.float64]] = field(default_factory=dict, repr=False)
    sections: Callable[[str], dict[str, Any]] | None = field(default=None, repr=False, compare=False)

    def on_axis(self, axis: str) -> Experiment:
        """The same record read as the record of another axis kind (``rotary``: rad, N m, kg m^2).

        The numbers stay; the dataset's :attr:`~ident.data.dataset.Dataset.axis` and the
        truth document's units, its parameters' descriptions (``moment of inertia of the
        joint``), its further :attr:`sections` and its ``axis_kind`` key change (:mod:`ident.units`).

        Examples
        --------
        >>> exp = generate("constant-velocity").on_axis("rotary")
        >>> exp.dataset.axis, exp.truth["axis_kind"], exp.truth["parameters"]["mass"]["unit"]
        ('rotary', 'rotary', 'kg m^2')
        >>> exp.truth["parameters"]["W"]["description"]
        'break-away torque of each element, alpha_i F_s (list)'
        """
        from dataclasses import replace

        from ident.modelfile import document_on_axis

        truth = document_on_axis(self.truth, axis)
        if self.sections is not None:
            truth.update(self.sections(axis))
        return replace(self, dataset=replace(self.dataset, axis=axis), truth=truth)


MAX_RECORD_SAMPLES = 20_000_000
"""Most samples of a planned or generated record (2e7: 2000 s at 10 kHz, a CSV of about 2 GB)."""


def check_record_size(samples: float, sample_time: float) -> None:
    """Refuse a record longer than :data:`MAX_RECORD_SAMPLES` before any of it is built (InputError).

    Examples
    --------
    >>> check_record_size(1e5, 1e-3)
    >>> check_record_size(4.8e10, 1e-9)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The record would hold 4.8e+10 samples (48 s at a sample time of 1e-09 s); at most ...
    """
    if not samples <= MAX_RECORD_SAMPLES:
        raise InputError(f"The record would hold {samples:.3g} samples ({samples * sample_time:.3g} s at a sample "
                         f"time of {sample_time:g} s); at most {MAX_RECORD_SAMPLES:.0e}: lengthen the sample time "
                         "or shorten the record (its holds, periods, stroke or frequencies)")


def smooth_profile(points: list[tuple[float, float]], sample_time: float) -> NDArray[np.float64]:
    """Sampled signal through ``(duration, target)`` points with raised-cosine transitions.

    Each point moves the signal from the previous target to ``target`` over ``duration``
    seconds along ``(1 - cos(pi s)) / 2``, so the signal and its derivative are
    continuous (zero slope at each target). The signal starts at 0.

    Examples
    --------
    >>> y = smooth_profile([(1.0, 2.0), (0.5, 2.0)], 0.25)
    >>> y.round(3).tolist()
    [0.0, 0.293, 1.0, 1.707, 2.0, 2.0, 2.0]
    """
    counts = [max(int(round(duration / sample_time)), 1) for duration, _ in points]
    check_record_size(sum(counts) + 1, sample_time)
    pieces = [np.zeros(1)]
    start = 0.0
    for n, (_, target) in zip(counts, points):
        s = np.arange(1, n + 1) / n
        pieces.append(start + (target - start) * 0.5 * (1.0 - np.cos(np.pi * s)))
        start = target
    return np.concatenate(pieces)


def _integrate(v: NDArray[np.float64], sample_time: float) -> NDArray[np.float64]:
    """Position from velocity by the trapezoidal rule, starting at 0."""
    return np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * sample_time)])


def seed_entries(seed: int, noise_seed: int | None = None) -> dict[str, int]:
    """A truth file's seeds: the one the user gave, and the noise's own where it is another.

    Examples
    --------
    >>> seed_entries(0), seed_entries(0, 1000)
    ({'seed': 0}, {'seed': 0, 'noise_seed': 1000})
    """
    return {"seed": seed} if noise_seed is None or noise_seed == seed else {"seed": seed, "noise_seed": noise_seed}


def _truth(plant: AxisPlant, name: str, setup: MeasurementSetup, seed: int, extra: dict[str, Any],
           noise_seed: int | None = None) -> dict[str, Any]:
    from ident.modelfile import model_to_dict

    generator = {"experiment": name, **seed_entries(seed, noise_seed), **asdict(setup), **extra}
    return model_to_dict(
        plant.friction,
        plant={"mass": plant.mass, "damping": plant.damping, "force_limit": plant.force_limit},
        fit={"source": f"ident generate {name} (seed {seed}): true parameters of the simulated axis"},
        extra={"generator": generator},
    )


def _run(
    name: str,
    plant: AxisPlant,
    setup: MeasurementSetup,
    seed: int,
    reference_velocity: NDArray[np.float64],
    external_force: NDArray[np.float64] | None,
    extra: dict[str, Any],
    noise_seed: int | None = None,
    start: float = 0.0,
) -> Experiment:
    """Run the reference on the axis; ``start`` [m]: where the axis and its reference start (0 is
    the middle of an encoder count; the record's positions are measured from the encoder's zero)."""
    Ts = setup.sample_time
    r = start + _integrate(reference_velocity, Ts)
    pid = PIDController.from_bandwidth(plant.mass, setup.bandwidth_hz, plant.damping, u_max=plant.force_limit)
    response = simulate_closed_loop(
        plant, pid, r, Ts, substeps=setup.substeps, reference_velocity=reference_velocity,
        reference_acceleration=np.gradient(reference_velocity, Ts), external_force=external_force,
        encoder_resolution=setup.encoder_resolution, x0=start,
    )
    rng = np.random.default_rng(seed if noise_seed is None else noise_seed)
    force = response.motor_force + setup.force_noise * rng.standard_normal(len(r))
    # The friction column is the friction without a position force g(x), as the realistic axis
    # writes it (the truth file holds g apart).
    friction = response.friction - position_force_of(plant.friction, response.position)
    dataset = Dataset(
        time=response.t, position=response.measured_position, force=force, reference=r,
        friction=friction, source=f"generated:{name}",
        meta={"experiment": name, "seed": seed},
    )
    return Experiment(name=name, dataset=dataset, truth=_truth(plant, name, setup, seed, extra, noise_seed),
                      response=response)


def plateau_velocities(v_min: float = 5e-5, v_max: float = 0.1, n: int = 14) -> NDArray[np.float64]:
    """Log-spaced plateau speeds [m/s] of the constant-velocity run (positive values).

    Examples
    --------
    >>> plateau_velocities(1e-4, 1e-1, 4).tolist()
    [0.0001, 0.001, 0.01, 0.1]
    """
    return np.geomspace(v_min, v_max, n)


def generate_constant_velocity(
    seed: int = 0,
    plant: AxisPlant | None = None,
    setup: MeasurementSetup = MeasurementSetup(),
    velocities: NDArray[np.float64] | None = None,
    hold_time: float = 1.5,
    max_travel: float = 0.05,
    max_acceleration: float = 1.0,
) -> Experiment:
    """Constant-velocity runs: plateaus in both directions for the friction-velocity map.

    For each speed ``v`` (default :func:`plateau_velocities`, 0.05 mm/s to 100 mm/s) the
    axis moves at ``+v``, stops, moves back at ``-v`` and stops, so it returns to its start
    and never leaves a stroke of ``max_travel``. Each plateau lasts ``hold_time`` seconds,
    shortened at high speed so that one plateau travels at most ``max_travel``.

    Parameters
    ----------
    seed : int
        Seed of the force noise.
    plant : AxisPlant, optional
        Simulated axis (default :func:`~ident.models.default_axis`).
    setup : MeasurementSetup
        Control and measurement settings.
    velocities : ndarray, optional
        Plateau speeds [m/s], positive.
    hold_time : float
        Plateau duration [s].
    max_travel : float
        Longest travel of one plateau [m].
    max_acceleration : float
        Peak acceleration of the speed changes [m/s^2].

    Examples
    --------
    >>> exp = generate_constant_velocity(seed=1, velocities=np.array([1e-2]), hold_time=0.3)
    >>> exp.dataset.n_samples, exp.truth["model"]
    (1301, 'gms')
    """
    plant = plant or default_axis()
    vr, extra = constant_velocity_reference(setup.sample_time, velocities, hold_time, max_travel, max_acceleration)
    return _run("constant-velocity", plant, setup, seed, vr, None, extra)


def constant_velocity_reference(
    sample_time: float,
    velocities: NDArray[np.float64] | None = None,
    hold_time: float = 1.5,
    max_travel: float = 0.05,
    max_acceleration: float = 1.0,
) -> tuple[NDArray[np.float64], dict[str, Any]]:
    """Reference velocity [m/s] of :func:`generate_constant_velocity` and its generator notes.

    Examples
    --------
    >>> vr, extra = constant_velocity_reference(1e-3, np.array([1e-2]), hold_time=0.3)
    >>> len(vr), float(vr.max()), extra["plateau_velocities"]
    (1301, 0.01, [0.01])
    """
    speeds = plateau_velocities() if velocities is None else np.asarray(velocities, dtype=float)
    points: list[tuple[float, float]] = [(0.2, 0.0)]
    for v in speeds:
        hold = min(hold_time, max_travel / v)
        ramp = max(0.05, math.pi / 2 * v / max_acceleration)
        for signed in (v, -v):
            points += [(ramp, signed), (hold, signed), (ramp, 0.0), (0.15, 0.0)]
    vr = smooth_profile(points, sample_time)
    extra = {"plateau_velocities": [float(v) for v in speeds], "hold_time": hold_time, "max_travel": max_travel}
    return vr, extra


def nested_reversals(amplitudes: tuple[float, ...]) -> list[float]:
    """Reversal points of a decaying oscillation: ``+A1, -A1, +A2, -A2, ..., 0``.

    Each loop lies inside the previous one: nested minor loops for non-local memory.

    Examples
    --------
    >>> nested_reversals((2.0, 1.0))
    [2.0, -2.0, 1.0, -1.0, 0.0]
    """
    points: list[float] = []
    for a in amplitudes:
        points += [a, -a]
    return points + [0.0]


def generate_presliding(
    seed: int = 0,
    plant: AxisPlant | None = None,
    setup: MeasurementSetup = MeasurementSetup(),
    amplitudes: tuple[float, ...] = (30e-6, 20e-6, 12e-6, 6e-6, 3e-6),
    frequency: float = 0.1,
    gross_amplitude: float = 1e-3,
    gross_frequency: float = 0.5,
    gross_cycles: int = 2,
    experiment_name: str = "presliding",
    *,
    noise_seed: int | None = None,
) -> Experiment:
    """Pre-sliding run: nested reversals from rest, then gross sliding.

    The reference starts at rest (virgin loading), visits the reversal points of
    :func:`nested_reversals` with half-cosine strokes at ``frequency`` (each stroke lasts
    half a period, as a sinusoid of that frequency would), then makes ``gross_cycles``
    sinusoidal cycles of ``gross_amplitude`` at ``gross_frequency``, whose speed passes
    through the Stribeck region (this part carries the attraction parameter ``C``); the
    gross cycles are half-cosine strokes between the reversal points, so they start and
    end at rest.

    Parameters
    ----------
    seed : int
        Seed of the record (of its force noise unless ``noise_seed`` is given), recorded in the truth.
    plant : AxisPlant, optional
        Simulated axis (default :func:`~ident.models.default_axis`).
    setup : MeasurementSetup
        Control and measurement settings.
    amplitudes : tuple of float
        Reversal amplitudes [m], decreasing; the first should exceed the pre-sliding range.
    frequency : float
        Frequency of the nested strokes [Hz] (default test: 0.1 Hz).
    gross_amplitude : float
        Amplitude of the gross-sliding cycles [m] (0 to leave them out).
    gross_frequency : float
        Their frequency [Hz].
    gross_cycles : int
        Their number.
    experiment_name : str
        Name recorded in the dataset and the truth file.
    noise_seed : int, optional
        Seed of the force noise when it is not ``seed`` (the truth's ``generator.noise_seed``).

    Examples
    --------
    >>> exp = generate_presliding(seed=0, amplitudes=(5e-6,), frequency=2.0, gross_amplitude=0.0)
    >>> bool(abs(exp.dataset.reference).max() <= 5e-6 + 1e-12), exp.name
    (True, 'presliding')
    """
    plant = plant or default_axis()
    vr, extra = presliding_reference(setup.sample_time, amplitudes, frequency, gross_amplitude, gross_frequency,
                                     gross_cycles)
    return _run(experiment_name, plant, setup, seed, vr, None, extra, noise_seed)


def presliding_reference(
    sample_time: float,
    amplitudes: tuple[float, ...] = (30e-6, 20e-6, 12e-6, 6e-6, 3e-6),
    frequency: float = 0.1,
    gross_amplitude: float = 1e-3,
    gross_frequency: float = 0.5,
    gross_cycles: int = 2,
) -> tuple[NDArray[np.float64], dict[str, Any]]:
    """Reference velocity [m/s] of :func:`generate_presliding` and its generator notes.

    Examples
    --------
    >>> vr, extra = presliding_reference(1e-3, (5e-6,), frequency=2.0, gross_amplitude=0.0)
    >>> len(vr), extra["amplitudes"]
    (1751, [5e-06])
    """
    Ts = sample_time
    stroke = 0.5 / frequency
    position = [(0.5, 0.0)] + [(stroke, p) for p in nested_reversals(amplitudes)] + [(0.5, 0.0)]
    if gross_amplitude > 0 and gross_cycles > 0:
        # Half-cosine strokes between +-A: the peak speed of a sine of that frequency, but
        # starting and ending at rest (no velocity step, no acceleration spike).
        half = 0.5 / gross_frequency
        gross = [(half / 2, gross_amplitude)]
        for _ in range(gross_cycles - 1):
            gross += [(half, -gross_amplitude), (half, gross_amplitude)]
        position += gross + [(half, -gross_amplitude), (half / 2, 0.0), (0.5, 0.0)]
    x = smooth_profile(position, Ts)
    vr = np.gradient(x, Ts)
    extra = {"amplitudes": list(amplitudes), "frequency": frequency, "gross_amplitude": gross_amplitude,
             "gross_frequency": gross_frequency, "gross_cycles": gross_cycles}
    return vr, extra


def multisine(
    frequencies: NDArray[np.float64], amplitude: float, period: float, sample_time: float, n_periods: int,
    seed: int,
) -> NDArray[np.float64]:
    """Periodic random-phase multisine [N]: equal amplitude lines at ``frequencies``.

    The frequencies are rounded to harmonics of ``1 / period`` so the signal is exactly
    periodic (no leakage over whole periods).

    Examples
    --------
    >>> u = multisine(np.array([1.0, 3.0]), 1.0, 1.0, 0.01, 2, seed=0)
    >>> len(u), bool(np.allclose(u[:100], u[100:]))
    (200, True)
    """
    rng = np.random.default_rng(seed)
    harmonics = np.unique(np.maximum(np.round(np.asarray(frequencies) * period), 1)).astype(int)
    phases = rng.uniform(0, 2 * np.pi, len(harmonics))
    t = np.arange(int(round(n_periods * period / sample_time))) * sample_time
    return amplitude * np.sin(2 * np.pi * np.outer(t, harmonics / period) + phases).sum(axis=1)


def generate_frf(
    seed: int = 0,
    plant: AxisPlant | None = None,
    setup: MeasurementSetup = MeasurementSetup(),
    velocity: float = 0.01,
    f_min: float = 2.0,
    f_max: float = 200.0,
    n_lines: int = 40,
    line_amplitude: float = 2.0,
    period: float = 1.0,
    n_periods: int = 24,
) -> Experiment:
    """FRF run: a periodic multisine force on top of a constant-velocity move.

    The axis accelerates to ``velocity``, settles for one period, runs ``n_periods``
    periods of the multisine (lines log-spaced from ``f_min`` to ``f_max``, rounded to
    harmonics of ``1 / period``) added to the motor force, then stops. The velocity
    stays positive, so friction acts as ``F_ss(v0) + (sigma_2 + s'(v0)) dv``: a constant
    plus extra damping; the truth file gives that effective damping.

    Parameters
    ----------
    seed : int
        Seed of the multisine phases and of the force noise.
    plant : AxisPlant, optional
        Simulated axis.
    setup : MeasurementSetup
        Control and measurement settings.
    velocity : float
        Speed of the move [m/s].
    f_min, f_max : float
        Frequency band [Hz].
    n_lines : int
        Number of log-spaced lines before rounding to harmonics.
    line_amplitude : float
        Amplitude of each line [N].
    period : float
        Multisine period [s].
    n_periods : int
        Number of periods recorded at constant speed.

    Examples
    --------
    >>> exp = generate_frf(seed=0, n_periods=1, n_lines=5)
    >>> exp.truth["generator"]["excitation_start"] > 0
    True
    """
    plant = plant or default_axis()
    vr, excitation, extra = frf_reference(setup.sample_time, seed, velocity, f_min, f_max, n_lines, line_amplitude,
                                          period, n_periods)
    static = plant.friction.static
    dv = max(1e-6 * abs(velocity), 1e-9)
    slope = float((static.force(velocity + dv) - static.force(velocity - dv)) / (2 * dv))
    extra.update({
        "effective_damping": plant.damping + slope,
        "effective_damping_note": "damping + dF_ss/dv at the move's speed: what an FRF of this record sees",
    })
    return _run("frf", plant, setup, seed, vr, excitation, extra)


def frf_reference(
    sample_time: float,
    seed: int = 0,
    velocity: float = 0.01,
    f_min: float = 2.0,
    f_max: float = 200.0,
    n_lines: int = 40,
    line_amplitude: float = 2.0,
    period: float = 1.0,
    n_periods: int = 24,
) -> tuple[NDArray[np.float64], NDArray[np.float64], dict[str, Any]]:
    """Reference velocity [m/s], multisine force [N] and notes of :func:`generate_frf`.

    The multisine phases are drawn with ``seed + 1``.

    Examples
    --------
    >>> vr, u, extra = frf_reference(1e-3, seed=0, n_periods=1, n_lines=5)
    >>> len(vr) == len(u), extra["excitation_start"] > 0
    (True, True)
    """
    Ts = sample_time
    ramp = max(0.1, math.pi / 2 * velocity / 1.0)
    vr = smooth_profile([(0.2, 0.0), (ramp, velocity), ((n_periods + 1.5) * period, velocity), (ramp, 0.0),
                         (0.3, 0.0)], Ts)
    start = int(round((0.2 + ramp + period) / Ts))
    excitation = np.zeros(len(vr))
    ms = multisine(np.geomspace(f_min, f_max, n_lines), line_amplitude, period, Ts, n_periods, seed + 1)
    excitation[start:start + len(ms)] = ms
    extra = {
        "velocity": velocity, "excitation_start": start * Ts, "excitation_stop": (start + len(ms)) * Ts,
        "period": period, "n_periods": n_periods, "line_amplitude": line_amplitude,
        "lines_hz": [float(f) for f in
                     np.unique(np.maximum(np.round(np.geomspace(f_min, f_max, n_lines) * period), 1)) / period],
    }
    return vr, excitation, extra


class PreslidingSettings(TypedDict):
    """Keyword arguments of :func:`generate_presliding` that shape the reversal pattern."""

    amplitudes: tuple[float, ...]
    frequency: float
    gross_amplitude: float
    gross_frequency: float
    gross_cycles: int


HELD_OUT_PRESLIDING: PreslidingSettings = dict(amplitudes=(25e-6, 15e-6, 8e-6, 4e-6, 2e-6), frequency=0.2,
                                               gross_amplitude=0.5e-3, gross_frequency=1.0, gross_cycles=2)
"""Settings of the held-out pre-sliding record: other reversal points and speeds than the fit record's."""


def generate_presliding_heldout(seed: int = 0, plant: AxisPlant | None = None,
                                setup: MeasurementSetup = MeasurementSetup()) -> Experiment:
    """A second pre-sliding record for validation only (:data:`HELD_OUT_PRESLIDING`).

    Nested reversals at 25, 15, 8, 4, 2 um at 0.2 Hz, then two 0.5 mm cycles at 1 Hz. Its
    noise is drawn with ``seed + 1000``, so it never repeats the fit record's noise; the truth
    records ``seed`` as given and that noise seed as ``generator.noise_seed``.

    Examples
    --------
    >>> exp = generate_presliding_heldout(seed=0)
    >>> exp.name, exp.truth["generator"]["amplitudes"][0]
    ('presliding-heldout', 2.5e-05)
    >>> exp.truth["generator"]["seed"], exp.truth["generator"]["noise_seed"], exp.dataset.meta["seed"]
    (0, 1000, 0)
    """
    return generate_presliding(seed=seed, plant=plant, setup=setup, experiment_name="presliding-heldout",
                               noise_seed=seed + 1000, **HELD_OUT_PRESLIDING)


def generate(name: str, seed: int = 0) -> Experiment:
    """Run the named default experiment (one of :data:`EXPERIMENTS`).

    Examples
    --------
    >>> generate("nothing")  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'name' parameter must be one of constant-velocity, presliding,
        presliding-heldout, frf. Got 'nothing' instead.
    >>> generate("frf", seed=-1)
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'seed' parameter must be an int >= 0. Got -1 instead.
    """
    from ident.errors import InputError

    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"The 'seed' parameter must be an int >= 0. Got {seed!r} instead.")
    makers: dict[str, Callable[..., Experiment]] = {
        "constant-velocity": generate_constant_velocity, "presliding": generate_presliding,
        "presliding-heldout": generate_presliding_heldout, "frf": generate_frf}
    if name not in makers:
        raise InputError(f"The 'name' parameter must be one of {', '.join(EXPERIMENTS)}. Got {name!r} instead.")
    return makers[name](seed=seed)
