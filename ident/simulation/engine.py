"""Closed-loop engine of one axis: the one hot path of the workbench.

A controller runs at the sample time ``Ts`` with zero-order hold; inside each sample the
plant ``mass a = u + f_ext - damping v - F_friction`` is integrated with ``substeps``
semi-implicit Euler steps of ``h = Ts / substeps``:

    v <- v + h (u + f_ext - damping v - F) / mass,   x <- x + h v,   F <- friction_step(v, h)

so the friction state sees exactly the displacement the mass makes. The friction kernels
integrate their own relaxations exactly; the step limit comes from the contact
stiffness: the pre-sliding spring ``k_tot = sum k_i`` (or ``sigma_0``) with the mass has
``w_c = sqrt(k_tot / mass)``, and semi-implicit Euler is stable for ``h w_c < 2``;
:func:`step_limit` reports it and :func:`simulate_closed_loop` refuses steps beyond it.
A static map has no state to hold the axis at rest, so a plant with one is stepped exactly
instead (:func:`static_exact_step`, ``exact`` of :func:`run_closed_loop`): it sticks while
the force stays within its break-away levels.

:func:`run_closed_loop` is the kernel: plain lists of numbers in and out, no objects, no
allocation per step. It is the plain-Python reference backend. The compiled backend
(:mod:`ident.kernels.native`, C source ``ident/kernels/ckernel.c``) runs the same arithmetic in
the same order on numpy buffers, 35-70x faster (60x for GMS with SMC at 10 kHz: about
0.33 ms of wall time per simulated second, see benchmarks/RESULTS.md);
:func:`simulate_closed_loop` picks it with ``backend="auto"`` whenever a C compiler is
available. Many scenarios at once: :func:`ident.simulation.batch.simulate_batch`.
"""

from __future__ import annotations

import inspect
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.control import CONTROL_STEPS, CascadeController, EMPSController, PIDController, SMCController
from ident.control.repetitive import RepetitiveControl, repetitive_step
from ident.errors import InputError, SimulationWarning
from ident.kernels import friction as kernels
from ident.kernels import native
from ident.kernels.layout import POSITION_HEADER
from ident.models.plant import AxisPlant
from ident.models.position import PositionDependent, at_position

if TYPE_CHECKING:
    from ident.simulation.replay import LoopProperties

BACKENDS = ("auto", "python", "c")
"""Engine backends: ``auto`` (compiled when available, else Python), ``python`` (the
plain-Python reference :func:`run_closed_loop`), ``c`` (compiled, an error if unavailable)."""

SIGNALS = ("t", "reference", "reference_velocity", "position", "measured_position", "velocity", "motor_force",
           "friction")
"""The signals of a :class:`ClosedLoopResponse` (its attributes), the names ``signals=`` selects from."""

OUTPUT_SIGNALS = ("t", "position", "measured_position", "velocity", "motor_force", "friction")
"""The signals the loop stores, one row each (the kernel's rows :data:`ident.kernels.native.OUTPUTS`, in
order); ``reference`` and ``reference_velocity`` are what the loop reads, always kept."""


def check_signals(signals: Sequence[str] | None) -> tuple[str, ...] | None:
    """The selection of a run's output signals in :data:`SIGNALS` order (``None``: all); InputError if bad.

    Examples
    --------
    >>> check_signals(["motor_force", "position"])
    ('position', 'motor_force')
    >>> check_signals(["speed"])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'signals' parameter has an unknown signal 'speed'; expected names among t, ...
    """
    if signals is None:
        return None
    if isinstance(signals, str) or not all(isinstance(name, str) for name in signals):
        raise InputError(f"The 'signals' parameter must be a sequence of signal names, e.g. ('position', "
                         f"'motor_force'). Got {signals!r} instead.")
    for name in signals:
        if name not in SIGNALS:
            raise InputError(f"The 'signals' parameter has an unknown signal {name!r}; expected names among "
                             f"{', '.join(SIGNALS)}.")
    return tuple(name for name in SIGNALS if name in signals)


def output_mask(signals: Sequence[str] | None) -> int:
    """The kernel's ``outputs`` mask of a selection (:meth:`~ident.kernels.native.KernelLibrary.simulate_many`).

    Examples
    --------
    >>> output_mask(None) == native.ALL_OUTPUTS, output_mask(("position", "motor_force"))
    (True, 18)
    """
    chosen = check_signals(signals)
    if chosen is None:
        return native.ALL_OUTPUTS
    return sum(1 << i for i, name in enumerate(OUTPUT_SIGNALS) if name in chosen)


def contact_stiffness(plant: AxisPlant) -> float:
    """Largest tangent stiffness of the friction contact [N/m] (0 for static maps)."""
    return float(plant.friction.contact_stiffness)


def step_limit(plant: AxisPlant) -> float:
    """Largest stable integration step [s] of the plant with its contact, ``2 / w_c``.

    Examples
    --------
    >>> round(step_limit(AxisPlant()) * 1e3, 3)  # 20 kg on 1.3e7 N/m
    2.457
    """
    k = contact_stiffness(plant)
    return math.inf if k <= 0 else 2.0 / math.sqrt(k / plant.mass)


def run_closed_loop(
    fk: int, fp: list[float], fs: list[float],
    ck: int, cp: list[float], cs: list[float],
    ob: list[float], obs: list[float],
    mass: float, damping: float, u_max: float,
    Ts: float, substeps: int,
    r: list[float], v_ref: list[float], a_ref: list[float], u_ff: list[float] | None, f_ext: list[float] | None,
    y_noise: list[float] | None,
    quantum: float, x0: float,
    out_x: list[float], out_y: list[float], out_v: list[float], out_u: list[float], out_f: list[float],
    rp: list[float] | None = None, rs: list[float] | None = None,
    lp: list[float] | None = None, ls: list[float] | None = None, command_scale: float = 1.0,
    per_substep: bool = False, exact: bool = False,
) -> None:
    """Plain-Python kernel of the closed loop (reference backend), the one loop of every simulation.

    Arguments are the kernel forms of the friction model (``fk, fp, fs``), of the
    controller (``ck, cp, cs``) and of the disturbance observer (``ob, obs``, see
    :func:`observer_kernel`; ``ob[0] = 0`` switches it off), the plant, the sample time and sub-steps, the
    per-sample signals (``u_ff``, ``f_ext``, ``y_noise``: None is all zero) and the output
    lists (filled in place, one value per sample: true position, position the controller
    read, velocity, command, friction force, each at the start of the sample).

    Per sample: the encoder reads the position with noise and quantisation; with loop
    properties ``lp, ls`` (:func:`loop_kernel`; None: none) the controller reads it
    through their FIR; the controller's force, plus a repetitive controller's on the error
    (``rp, rs``, :meth:`~ident.control.repetitive.RepetitiveControl.kernel`; None: none)
    and the observer's estimate, is limited to ``u_max``; with loop properties it is then
    scaled by ``command_scale`` to command units, held back by the delay line, limited to
    the loop's saturation and made a force by the drive gain, the previous command acting
    for the first ``lag_substeps`` sub-steps. The force of ``f_ext`` (per sample, or per
    sub-step with ``per_substep``) is added and the plant ``mass a = force - damping v - F``
    is advanced by ``substeps`` semi-implicit Euler steps with the friction kernel, or,
    with ``exact`` and a static map (alone or with a position force, held over each sub-step at
    its start), exactly (:func:`static_exact_step`): it sticks while the force stays within its
    static level.
    """
    friction_step = kernels.STEPS[fk]
    control_step = CONTROL_STEPS[ck]
    h = Ts / substeps
    x = x0
    v = 0.0
    F = friction_step(fp, fs, 0.0, 0.0)
    inv_m = 1.0 / mass
    # A static map, alone or with a position force around it (whose parameters start with the same
    # static block): g(x) is held over each sub-step at its start, as a force on the mass.
    exact = exact and (fk == kernels.STATIC or fk == kernels.POSITION and int(fp[10]) == kernels.STATIC)
    at_g = POSITION_HEADER + int(fp[11]) if exact and fk == kernels.POSITION else 0
    if at_g:  # at rest the map holds g(x0) as it holds any force (below), up to its break-away levels
        F = (fp[1] if -F > fp[1] else -fp[6] if -F < -fp[6] else -F) + F
    gain, u_sat, n_delay, lag, n_taps = 1.0, math.inf, 0, 0, 1
    if lp is not None and ls is not None:
        gain, u_sat, n_delay, lag, n_taps = lp[0], lp[1], int(lp[2]), int(lp[3]), int(lp[4])
    hist0 = 3
    line0 = 3 + n_taps - 1
    for k in range(len(r)):
        y = x if y_noise is None else x + y_noise[k]
        if quantum > 0.0:
            y = quantum * math.floor(y / quantum + 0.5)
        if lp is not None and ls is not None:
            # The controller reads the encoder through the loop's FIR (newest tap first).
            if ls[0] != 0.0:
                for i in range(n_taps - 1):
                    ls[hist0 + i] = y
                ls[0] = 0.0
            ym = y
            y = lp[5] * ym
            for i in range(1, n_taps):
                y += lp[5 + i] * ls[hist0 + i - 1]
            for i in range(n_taps - 2, 0, -1):
                ls[hist0 + i] = ls[hist0 + i - 1]
            if n_taps > 1:
                ls[hist0] = ym
        uff = 0.0 if u_ff is None else u_ff[k]
        u = control_step(cp, cs, r[k], v_ref[k], a_ref[k], y, uff, Ts)
        if rp is not None and rs is not None:
            u += repetitive_step(rp, rs, r[k] - y)
        if ob[0] != 0.0:
            # Extended-state observer of the lumped disturbance force (friction and more).
            m_hat, d_hat, l1, l2, l3 = ob[1], ob[2], ob[3], ob[4], ob[5]
            if obs[3] != 0.0:
                obs[0] = y
                obs[3] = 0.0
            u += obs[2]
            if u > u_max:
                u = u_max
            elif u < -u_max:
                u = -u_max
            ex = y - obs[0]
            x_hat, v_hat = obs[0], obs[1]
            obs[0] = x_hat + Ts * (v_hat + l1 * ex)
            # Its force is the command less the friction feedforward: it estimates what the
            # feedforward leaves of the disturbance, so that the two add up to it.
            obs[1] = v_hat + Ts * ((u - uff - d_hat * v_hat - obs[2]) / m_hat + l2 * ex)
            obs[2] -= Ts * m_hat * l3 * ex
        if u > u_max:
            u = u_max
        elif u < -u_max:
            u = -u_max
        force_prev = force = u
        if lp is not None and ls is not None:
            u = u * command_scale
            if n_delay > 0:
                j = line0 + int(ls[1])
                u, ls[j] = ls[j], u
                ls[1] = float((int(ls[1]) + 1) % n_delay)
            if u > u_sat:
                u = u_sat
            elif u < -u_sat:
                u = -u_sat
            force_prev = gain * ls[2]
            force = gain * u
            ls[2] = u
        out_x[k] = x
        out_y[k] = y
        out_v[k] = v
        out_u[k] = u
        out_f[k] = F
        base = k * substeps
        if exact:
            for i in range(substeps):
                fi = force_prev if i < lag else force
                fe = 0.0 if f_ext is None else (f_ext[base + i] if per_substep else f_ext[k])
                fg = kernels.position_force_value(fp, at_g, int(fp[13]), int(fp[14]), x) if at_g else 0.0
                net = fi + fe - fg
                x, v = static_exact_step(fp, x, v, net, inv_m, damping, h)
            # At rest the map holds the force on the mass, up to its break-away levels.
            F = kernels.static_step(fp, [], v, h) if v != 0.0 else (fp[1] if net > fp[1] else
                                                                    -fp[6] if net < -fp[6] else net)
            if at_g:
                fs[0] = x
                F += kernels.position_force_value(fp, at_g, int(fp[13]), int(fp[14]), x)
        elif lag == 0 and not per_substep:
            force = force + (0.0 if f_ext is None else f_ext[k])
            for _ in range(substeps):
                v += h * (force - damping * v - F) * inv_m
                x += h * v
                F = friction_step(fp, fs, v, h)
        else:
            for i in range(substeps):
                fi = force_prev if i < lag else force
                fe = 0.0 if f_ext is None else (f_ext[base + i] if per_substep else f_ext[k])
                v += h * (fi + fe - damping * v - F) * inv_m
                x += h * v
                F = friction_step(fp, fs, v, h)


def observer_kernel(mass: float, damping: float, bandwidth_hz: float) -> tuple[list[float], list[float]]:
    """Parameters and initial state of the disturbance observer (``bandwidth_hz = 0``: off).

    A third-order extended-state observer on the encoder position estimates the lumped
    force ``F_d`` in ``mass a = u - u_ff - damping v - F_d`` (friction and model error, less
    the friction feedforward ``u_ff`` the command holds) with a triple pole at ``-w``
    (``w = 2 pi bandwidth_hz``); the controller adds the estimate to its command, so that
    feedforward and estimate together compensate the disturbance. Gains: ``l1 = 3 w``,
    ``l2 = 3 w^2``, ``l3 = w^3``.

    Examples
    --------
    >>> observer_kernel(20.0, 0.0, 0.0)[0][0]
    0.0
    """
    w = 2.0 * math.pi * bandwidth_hz
    on = 1.0 if bandwidth_hz > 0 else 0.0
    return [on, float(mass), float(damping), 3.0 * w, 3.0 * w**2, w**3], [0.0, 0.0, 0.0, 1.0]


def check_run(plant: AxisPlant, reference: ArrayLike, sample_time: float, substeps: int,
              backend: str, h_max: float | None = None, shared: dict[Any, Any] | None = None) -> NDArray[np.float64]:
    """The reference as a float array, after the checks every engine run makes (InputError).

    Backend name, a 1-D reference of at least 2 samples, a positive sample time, an int
    ``substeps >= 1`` and an integration step below :func:`step_limit` (``h_max`` [s]: that
    limit when the caller has it already, e.g. once per plant of a batch; None: computed);
    ``shared``: a batch's memo (:func:`_prepare`), where a reference array is checked for finite
    samples once for all its runs.
    """
    if backend not in BACKENDS:
        raise InputError(f"The 'backend' parameter must be one of {', '.join(BACKENDS)}. Got {backend!r} instead.")
    try:
        r = np.ascontiguousarray(reference, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"The 'reference' parameter must be a 1-D array of positions [m]. "
                         f"Got {type(reference).__name__} instead.") from None
    if r.ndim != 1 or len(r) < 2:
        raise InputError(f"The 'reference' parameter must be a 1-D array of at least 2 samples [m]. "
                         f"Got shape {r.shape} instead.")
    _finite(r, "reference", "m", shared)
    if not (isinstance(sample_time, (int, float, np.integer, np.floating)) and sample_time > 0
            and math.isfinite(sample_time)):
        raise InputError(f"The 'sample_time' parameter must be a positive number in s. Got {sample_time!r} instead.")
    if isinstance(substeps, bool) or not isinstance(substeps, (int, float, np.integer, np.floating)) \
            or not math.isfinite(substeps) or int(substeps) != substeps or substeps < 1:
        raise InputError(f"The 'substeps' parameter must be an int >= 1. Got {substeps!r} instead.")
    h_max = step_limit(plant) if h_max is None else h_max
    if sample_time / substeps >= h_max:
        need = math.ceil(sample_time / h_max * 1.25)
        raise InputError(
            f"integration step {sample_time / substeps:.3g} s exceeds the stability limit {h_max:.3g} s "
            f"of the contact stiffness; use substeps >= {need}"
        )
    return r


class _NotSelected:
    """The value of a signal a run did not store (:func:`simulate_closed_loop`'s ``signals``)."""

    def __repr__(self) -> str:
        return "<not selected>"

    def __reduce__(self) -> str:
        # The one instance after pickling too (responses back from a process pool).
        return "NOT_SELECTED"


NOT_SELECTED: Any = _NotSelected()
"""What a :class:`ClosedLoopResponse` holds for a signal not selected; reading it raises AttributeError."""


@dataclass(frozen=True, eq=False)
class ClosedLoopResponse:
    """Samples of a closed-loop run, one per controller sample (values at its start).

    A run simulated with ``signals=`` holds only those (and ``reference``,
    ``reference_velocity``); reading another raises AttributeError with the reason (so does
    ``dataclasses.replace`` or ``asdict`` of such a response). Responses compare by
    identity (their arrays have no single truth value).

    Attributes
    ----------
    t : ndarray
        Time [s].
    reference, reference_velocity : ndarray
        Position reference [m] and its velocity [m/s].
    position : ndarray
        True position [m].
    measured_position : ndarray
        Encoder reading with noise and quantisation [m] (through the loop's FIR with loop properties).
    velocity : ndarray
        True velocity [m/s].
    motor_force : ndarray
        Force of the motor, after saturation, plus the external force [N].
    friction : ndarray
        Friction force [N]; for a static map at rest, the force it holds (within its
        break-away levels).
    """

    t: NDArray[np.float64]
    reference: NDArray[np.float64]
    reference_velocity: NDArray[np.float64]
    position: NDArray[np.float64]
    measured_position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    motor_force: NDArray[np.float64]
    friction: NDArray[np.float64]

    def __post_init__(self) -> None:
        # A signal not selected is not held: reading it falls to __getattr__, which says why (the
        # other reads stay plain attribute reads: a batch makes millions).
        held = object.__getattribute__(self, "__dict__")
        for name in [name for name, value in held.items() if value is NOT_SELECTED]:
            del held[name]

    def __getattr__(self, name: str) -> Any:
        held = self.__dict__
        rows = held.get("_rows")
        if rows is not None and name in SIGNALS:
            # A signal of the compiled loop's buffer, made (a view of its row) the first time it is read:
            # a reduce that reads two signals of a short run does not pay for the others.
            value = rows[0].signal(rows[1], name)
            if value is not None:
                held[name] = value
                return value
        if name in SIGNALS:
            raise AttributeError(f"{name} was not selected in this run (signals={self.signals}); simulate it with "
                                 f"{name!r} among signals (or signals=None: all)")
        derived = getattr(type(self), name, None)
        if isinstance(derived, property):
            # A property that reads a signal not held (``error``): its own error, which names that signal.
            return derived.__get__(self)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def __repr__(self) -> str:
        return f"ClosedLoopResponse(samples={len(self.reference)}, signals={self.signals})"

    def __getstate__(self) -> dict[str, Any]:
        # Pickled (a process pool's result) with its signals, not the buffer they are read from.
        return {name: getattr(self, name) for name in self.signals}

    @property
    def signals(self) -> tuple[str, ...]:
        """The signals this response holds (:data:`SIGNALS` order)."""
        held = self.__dict__
        rows = held.get("_rows")
        return tuple(name for name in SIGNALS if name in held or rows is not None and rows[0].holds(name))

    @property
    def error(self) -> NDArray[np.float64]:
        """Tracking error ``reference - position`` [m]."""
        return self.reference - self.position

    def to_pandas(self):  # -> pandas.DataFrame
        """The signals held as a DataFrame, indexed by time when ``t`` is among them."""
        import pandas as pd

        frame = pd.DataFrame({name: getattr(self, name) for name in self.signals})
        return frame.set_index("t") if "t" in self.signals else frame


def simulate_closed_loop(
    plant: AxisPlant,
    controller: PIDController | SMCController | CascadeController | EMPSController,
    reference: ArrayLike,
    sample_time: float,
    substeps: int = 10,
    reference_velocity: ArrayLike | None = None,
    reference_acceleration: ArrayLike | None = None,
    feedforward_force: ArrayLike | None = None,
    external_force: ArrayLike | None = None,
    position_noise: ArrayLike | None = None,
    encoder_resolution: float = 0.0,
    x0: float = 0.0,
    observer_bandwidth_hz: float = 0.0,
    repetitive: RepetitiveControl | None = None,
    loop: LoopProperties | None = None,
    command_scale: float = 1.0,
    backend: str = "auto",
    signals: Sequence[str] | None = None,
) -> ClosedLoopResponse:
    """Run one axis in closed loop on a sampled reference.

    A plant whose friction is a static map (with or without a position force) is stepped
    exactly (:func:`static_exact_step`): it sticks at rest while the force on the mass stays
    within the break-away levels, where the map alone, stepped like a model with a state,
    would switch sign from step to step.

    Parameters
    ----------
    plant : AxisPlant
        Mass, damping, friction and force limit.
    controller : PIDController or SMCController
        Controller (kernel form: ``controller.kernel()``).
    reference : array_like
        Position reference at each controller sample [m].
    sample_time : float
        Controller sample time ``Ts`` [s].
    substeps : int
        Plant integration steps per sample (``h = Ts / substeps`` must be below
        :func:`step_limit`).
    reference_velocity, reference_acceleration : array_like, optional
        Feedforward signals [m/s], [m/s^2]; default: central differences of ``reference``.
    feedforward_force : array_like, optional
        Feedforward force the controller adds to its command before saturation, e.g.
        friction compensation computed from the reference [N].
    external_force : array_like, optional
        Force added to the motor force, e.g. an excitation multisine [N].
    position_noise : array_like, optional
        Noise added to the position before quantisation [m] (draw it from a seeded
        generator; the engine holds no random state).
    encoder_resolution : float
        Encoder quantum [m] (0: none).
    x0 : float
        Initial position [m].
    observer_bandwidth_hz : float
        Bandwidth of the disturbance observer [Hz] (0: no observer); it uses the
        controller's model mass and damping (:func:`observer_kernel`).
    repetitive : RepetitiveControl, optional
        A repetitive controller whose force is added to the controller's before the
        saturation (its period in samples of this run); None: none.
    loop : LoopProperties, optional
        Loop properties of a drive (:class:`ident.simulation.replay.LoopProperties`): the
        controller reads the encoder through their FIR; its force, limited to the plant's
        force limit, times ``command_scale`` is the command, which the delay line holds
        back, the saturation limits [cmd] and the drive gain makes a force again [N/cmd].
        None: none (the force limit alone).
    command_scale : float
        Command per newton of the controller's force [cmd/N] with ``loop`` (typically
        ``1 / drive_gain``).
    backend : {"auto", "python", "c"}
        ``auto``: the compiled kernel when a C compiler is available (built once and
        cached, see :mod:`ident.kernels.native`), else the plain-Python reference
        with a one-time :class:`~ident.kernels.native.CompiledBackendWarning`;
        ``python``: the reference :func:`run_closed_loop`; ``c``: compiled, or
        ``RuntimeError``. All give the same numbers to rounding a step (~1e-16 relative); a loop
        that amplifies rounding (encoder quantisation, a sign-law SMC) then differs at its noise
        level (docs/install.md).
    signals : sequence of str, optional
        The response's signals to keep (names of :data:`SIGNALS`, e.g. ``("position",
        "motor_force")``); the others are neither allocated nor stored by the loop (8 bytes
        per sample each), and reading them raises AttributeError. ``reference`` and
        ``reference_velocity`` are always kept. The numbers are the same. None: all.

    Returns
    -------
    ClosedLoopResponse

    Raises
    ------
    InputError
        A bad argument, checked before the run: a reference that is not a 1-D array of at
        least 2 samples, a NaN or inf in it or in a per-sample signal (naming the argument
        and the sample), a signal of another length, a bad sample time, ``substeps`` or
        scalar setting, a step above the stability limit.

    Warns
    -----
    SimulationWarning
        The loop diverged (:func:`divergence`): it says which signal left the bounds first,
        and when. The response is returned as it is (NaN from that sample on).

    Examples
    --------
    >>> from ident.models import GMS
    >>> plant = AxisPlant(friction=GMS())
    >>> pid = PIDController.from_bandwidth(plant.mass, 20.0)
    >>> t = np.arange(0, 0.5, 1e-3)
    >>> res = simulate_closed_loop(plant, pid, 1e-3 * np.minimum(t / 0.1, 1.0), 1e-3)
    >>> bool(abs(res.position[-1] - 1e-3) < 2e-6)
    True
    >>> ref = simulate_closed_loop(plant, pid, 1e-3 * np.minimum(t / 0.1, 1.0), 1e-3, backend="python")
    >>> bool(np.allclose(ref.position, res.position, rtol=1e-12, atol=0.0))
    True
    >>> lean = simulate_closed_loop(plant, pid, 1e-3 * np.minimum(t / 0.1, 1.0), 1e-3, signals=["position"])
    >>> bool(np.array_equal(lean.position, res.position)), lean.signals
    (True, ('reference', 'reference_velocity', 'position'))
    """
    call = _prepare(plant, controller, reference, sample_time, substeps, reference_velocity, reference_acceleration,
                    feedforward_force, external_force, position_noise, encoder_resolution, x0, observer_bandwidth_hz,
                    repetitive, loop, command_scale, backend, signals)
    response = _run_calls([call], backend)[0]
    warn_diverged(response)
    return response


DIVERGED_FACTOR = 1e3
"""A run whose last position is farther from zero than this many times ``max(1, |x0|, peak |reference|)``
[m] has diverged (:func:`divergence`), as has one whose last sample is NaN or inf."""


def divergence(response: ClosedLoopResponse) -> str | None:
    """Why the run of ``response`` diverged, with the time it did, or None when it did not.

    O(1) for a run that did not (its last sample is read): a run diverged when a stored
    signal's last sample is NaN or inf, or the last position lies beyond
    :data:`DIVERGED_FACTOR` times ``max(1, |x0|, peak |reference|)``. Only then are the
    samples searched for the first that went non-finite or out of that bound. Only the
    stored signals (``signals=``) are read.

    Examples
    --------
    >>> from ident.models import GMS
    >>> plant = AxisPlant(friction=GMS())
    >>> t = np.arange(0, 1.0, 1e-3)
    >>> stable = simulate_closed_loop(plant, PIDController.from_bandwidth(20.0, 20.0), 1e-3 * np.sin(t), 1e-3)
    >>> divergence(stable) is None
    True
    """
    call, out = response.__dict__["_rows"]
    rows = _ROWS_OF[call.outputs]
    n, ts, x0 = out.shape[1], call.args[11], call.args[20]
    if not n:
        return None
    first, what = n, ""
    if not np.isfinite(out[:, -1]).all():
        for name, row in rows.items():
            bad = np.flatnonzero(~np.isfinite(out[row]))
            if bad.size and int(bad[0]) < first:
                first, what = int(bad[0]), f"the {name.replace('_', ' ')} is {float(out[row, bad[0]])!r}"
    elif "position" in rows:
        x = out[rows["position"]]
        floor = DIVERGED_FACTOR * max(1.0, abs(x0))
        if abs(float(x[-1])) > floor:
            r = call.r
            bound = max(floor, DIVERGED_FACTOR * max(float(r.max()), -float(r.min())))
            beyond = np.flatnonzero(np.abs(x) > bound)
            if beyond.size:
                first = int(beyond[0])
                what = (f"the position reaches {float(x[first]):.4g} (more than {DIVERGED_FACTOR:g} times "
                        f"max(1, |x0|, peak |reference|) = {bound / DIVERGED_FACTOR:.4g})")
    if not what:
        return None
    return (f"the closed loop diverged: {what} from t = {first * ts:.6g} s (sample {first} of {n}); the samples "
            f"after it are not usable (check the controller's gains against the plant and the sample time)")


def warn_diverged(response: ClosedLoopResponse) -> None:
    """Warn with :class:`~ident.errors.SimulationWarning` when the run diverged (:func:`divergence`)."""
    reason = divergence(response)
    if reason is not None:
        warnings.warn(reason, SimulationWarning, stacklevel=3)


_ROW_SLOTS: tuple[tuple[int, ...], ...] = tuple(
    tuple(bin(mask & ((1 << i) - 1)).count("1") if mask >> i & 1 else -1 for i in range(native.MANY_ROWS))
    for mask in range(native.ALL_OUTPUTS + 1))
"""Per ``outputs`` mask, the buffer row of each of :data:`OUTPUT_SIGNALS` (-1: not stored); the row
after them is ``v_ref`` when the run has none."""

_ROWS_OF: tuple[dict[str, int], ...] = tuple(
    {name: slot for name, slot in zip(OUTPUT_SIGNALS, _ROW_SLOTS[mask]) if slot >= 0}
    for mask in range(native.ALL_OUTPUTS + 1))
"""Per ``outputs`` mask, the buffer row of each stored signal of :data:`OUTPUT_SIGNALS`."""


class _Call(NamedTuple):
    """One run in kernel form after the checks: the arguments of the kernel and what the response needs."""

    args: tuple[Any, ...]
    r: NDArray[np.float64]
    external: NDArray[np.float64] | None
    drive_gain: float | None
    outputs: int = native.ALL_OUTPUTS

    @property
    def shape(self) -> tuple[int, int]:
        """Shape of the run's buffer of :meth:`~ident.kernels.native.KernelLibrary.simulate_many`."""
        return native.many_rows(self.args[14] is not None, self.args[15] is not None, self.outputs), len(self.r)

    def response(self, out: NDArray[np.float64]) -> ClosedLoopResponse:
        """The response of the buffer of :meth:`~ident.kernels.native.KernelLibrary.simulate_many`
        (the rows of t, x, y, v, u, f that ``outputs`` selects, then v_ref when the run has none).

        The response holds the buffer and makes each signal from it when first read
        (:meth:`signal`: a reduce pays only for what it reads); it is made without the frozen
        dataclass's ``__init__`` (which sets each field through ``object.__setattr__``) and reads,
        compares and pickles as one of its constructor.
        """
        response = object.__new__(ClosedLoopResponse)
        given = self.args[14]
        held = {"reference": self.r, "_rows": (self, out)}
        if given is not None:
            held["reference_velocity"] = given
        if (self.drive_gain is not None or self.external is not None) and "motor_force" in _ROWS_OF[self.outputs]:
            # A new array rather than a view of the buffer: made now, so that a buffer the caller reuses
            # for a later run cannot change it (the views read the buffer as the caller left it).
            held["motor_force"] = self.signal(out, "motor_force")
        object.__setattr__(response, "__dict__", held)
        return response

    def holds(self, name: str) -> bool:
        """Whether the buffer has the signal ``name`` (:data:`SIGNALS`) of the run's response."""
        return name in _ROWS_OF[self.outputs] or name == "reference_velocity" and self.args[14] is None

    def signal(self, out: NDArray[np.float64], name: str) -> NDArray[np.float64] | None:
        """The signal ``name`` of the run's response from its buffer ``out`` (None: not stored)."""
        if name == "reference_velocity":
            return out[self.outputs.bit_count()] if self.args[14] is None else None
        row = _ROWS_OF[self.outputs].get(name)
        if row is None:
            return None
        value = out[row]
        if name == "motor_force":
            value = value if self.drive_gain is None else self.drive_gain * value
            value = value if self.external is None else value + self.external
        return value

    def run_python(self) -> ClosedLoopResponse:
        """The run on the plain-Python reference :func:`run_closed_loop`."""
        (fk, fp, fs, ck, cp, cs, ob, obs, mass, damping, u_max, sample_time, substeps, r, vr, ar, ff, fe, yn,
         quantum, x0, rp, rs, lp, ls, command_scale) = self.args
        n = len(r)
        # The states may be shared with other runs (a batch's kernel forms, made once): the loop updates copies.
        fs, cs, obs = list(fs), list(cs), list(obs)
        rs = None if rs is None else list(rs)
        ls = None if ls is None else list(ls)
        # Default feedforward signals: central differences of the reference.
        vr = np.gradient(r, sample_time) if vr is None else vr
        ar = np.gradient(vr, sample_time) if ar is None else ar
        zeros = [0.0] * n
        # NaN until written: a run that blows up (an overflow or a division by zero in Python's floats, where
        # the compiled loop goes on with inf and NaN) keeps NaN from the sample it stopped at, as the compiled one.
        outs = [[math.nan] * n for _ in range(5)]
        try:
            run_closed_loop(fk, fp, fs, ck, cp, cs, ob, obs, mass, damping, u_max, sample_time, substeps, r.tolist(),
                            vr.tolist(), ar.tolist(), zeros if ff is None else ff.tolist(),
                            zeros if fe is None else fe.tolist(), zeros if yn is None else yn.tolist(), quantum, x0,
                            outs[0], outs[1], outs[2], outs[3], outs[4], rp, rs, lp, ls, command_scale,
                            exact=True)
        except ArithmeticError:
            pass  # diverged: the samples from there on stay NaN (warn_diverged says when)
        except ValueError as exc:
            if "math domain error" not in str(exc):
                raise
        # Every row is computed (the reference loop stores them all); the selected ones are kept.
        rows = [np.arange(n) * sample_time if self.outputs & 1 else None,
                *(np.array(o) if self.outputs >> (i + 1) & 1 else None for i, o in enumerate(outs))]
        kept = [row for row in rows if row is not None]
        kept = kept if self.args[14] is not None else [*kept, vr]
        return self.response(np.stack(kept) if kept else np.empty((0, n)))


def _once(shared: dict[Any, Any], make: Callable[..., Any], obj: Any, *extra: Any) -> Any:
    """``make(obj, *extra)``, made once per object (and ``extra``) in ``shared``, which keeps the object
    (so that its id is not reused while the entry lives)."""
    key = (make, id(obj), *extra)
    hit = shared.get(key)
    if hit is None or hit[0] is not obj:
        hit = shared[key] = (obj, make(obj, *extra))
    return hit[1]


def _kernel(obj: Any) -> Any:
    """``obj.kernel()`` (a controller's or a repetitive controller's kernel form)."""
    return obj.kernel()


def _loop_kernel(loop: LoopProperties, substeps: int) -> tuple[list[float], list[float]]:
    """The kernel form of loop properties at ``substeps`` sub-steps per sample."""
    return loop.kernel(substeps)


def _plant_kernel(plant: AxisPlant) -> tuple[float, tuple[int, list[float], list[float]] | None,
                                             tuple[float, float, float]]:
    """A plant's :func:`step_limit`, the kernel form of its friction model (None for a model with a
    position force: its state starts at each run's start position), and its mass, damping and force
    limit as floats."""
    friction = plant.friction
    return (step_limit(plant), None if isinstance(friction, PositionDependent) else friction.kernel(),
            (float(plant.mass), float(plant.damping), float(plant.force_limit)))


def _samples(name: str, value: ArrayLike | None, n: int, unit: str,
             shared: dict[Any, Any] | None = None) -> NDArray[np.float64] | None:
    """A per-sample signal as a finite float array of ``n`` samples (InputError otherwise), or None."""
    if value is None:
        return None
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"The {name!r} parameter must be an array of numbers [{unit}]. "
                         f"Got {type(value).__name__} instead.") from None
    if arr.shape != (n,):
        raise InputError(f"The {name!r} parameter must have the length of reference ({n}). "
                         f"Got shape {arr.shape} instead.")
    _finite(arr, name, unit, shared)
    return arr


def _finite(values: NDArray[np.float64], name: str, unit: str, shared: dict[Any, Any] | None) -> None:
    """:func:`check_finite_samples`, once per array in ``shared`` (a batch's runs share their
    reference, noise and feedforward arrays: each is checked once, not once a run)."""
    if shared is None:
        check_finite_samples(name, values, unit)
    else:
        _once(shared, _check_finite, values, name, unit)


def _check_finite(values: NDArray[np.float64], name: str, unit: str) -> bool:
    """:func:`check_finite_samples` as a maker of :func:`_once` (True: checked)."""
    check_finite_samples(name, values, unit)
    return True


def check_finite_samples(name: str, values: NDArray[np.float64], unit: str) -> None:
    """InputError naming ``name`` and its first NaN or inf sample, when it has one.

    One vectorised pass; only a signal that has one is searched for the sample.

    Examples
    --------
    >>> check_finite_samples("reference", np.array([0.0, np.nan, 1.0]), "m")
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'reference' parameter must be finite [m]: sample 1 (0-based) is nan.
    """
    finite = np.isfinite(values)
    if finite.all():
        return
    bad = np.flatnonzero(~finite)
    i = int(bad[0])
    more = f" ({bad.size} non-finite samples in all)" if bad.size > 1 else ""
    raise InputError(f"The {name!r} parameter must be finite [{unit}]: sample {i} (0-based) is "
                     f"{float(values.flat[i])!r}{more}.")


def _check_scalars(encoder_resolution: float, x0: float, observer_bandwidth_hz: float,
                   command_scale: float) -> None:
    """The scalar settings of a run: finite numbers, the resolution and the bandwidth >= 0 (InputError)."""
    try:  # the common case in one expression (a batch makes thousands of runs)
        if encoder_resolution >= 0.0 and observer_bandwidth_hz >= 0.0 \
                and math.isfinite(encoder_resolution + x0 + observer_bandwidth_hz + command_scale):
            return
    except (TypeError, ValueError):
        pass  # not numbers: named below
    for name, value, unit, low in (("encoder_resolution", encoder_resolution, "m", 0.0), ("x0", x0, "m", None),
                                   ("observer_bandwidth_hz", observer_bandwidth_hz, "Hz", 0.0),
                                   ("command_scale", command_scale, "cmd/N", None)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not math.isfinite(value) or (low is not None and value < low):
            bound = "" if low is None else f" >= {low:g}"
            raise InputError(f"The {name!r} parameter must be a finite number{bound} [{unit}]. "
                             f"Got {value!r} instead.")


def _prepare(
    plant: AxisPlant, controller: PIDController | SMCController | CascadeController | EMPSController,
    reference: ArrayLike, sample_time: float, substeps: int, reference_velocity: ArrayLike | None,
    reference_acceleration: ArrayLike | None, feedforward_force: ArrayLike | None, external_force: ArrayLike | None,
    position_noise: ArrayLike | None, encoder_resolution: float, x0: float, observer_bandwidth_hz: float,
    repetitive: RepetitiveControl | None, loop: LoopProperties | None, command_scale: float, backend: str,
    signals: Sequence[str] | None = None, shared: dict[Any, Any] | None = None,
) -> _Call:
    """The checks of :func:`simulate_closed_loop` and the kernel form of its arguments.

    ``shared``: a dict that the caller keeps over many runs (a batch's), where what runs of the
    same objects have in common is made once: a plant's step limit and the kernel form of its
    friction model, those of a controller, a repetitive controller and loop properties (their vectors are
    then shared between the runs: the compiled loop and the Python reference update copies), and the
    finite-sample check of each input array (the arrays must not change while the dict is kept).
    """
    memo: dict[Any, Any] = {} if shared is None else shared
    outputs = native.ALL_OUTPUTS if signals is None else output_mask(signals)
    h_max, friction, plant_values = _once(memo, _plant_kernel, plant)
    r = check_run(plant, reference, sample_time, substeps, backend, h_max, shared)
    n = len(r)
    # (Most runs have few of these: the common None is not a call.)
    vr = None if reference_velocity is None else _samples("reference_velocity", reference_velocity, n, "m/s",
                                                          shared)
    ar = None if reference_acceleration is None else _samples("reference_acceleration", reference_acceleration, n,
                                                              "m/s^2", shared)
    ff = None if feedforward_force is None else _samples("feedforward_force", feedforward_force, n, "N", shared)
    fe = None if external_force is None else _samples("external_force", external_force, n, "N", shared)
    yn = None if position_noise is None else _samples("position_noise", position_noise, n, "m", shared)
    _check_scalars(encoder_resolution, x0, observer_bandwidth_hz, command_scale)
    # A position force starts at the plant's initial position, not at x = 0.
    fk, fp, fs = at_position(plant.friction, x0).kernel() if friction is None else friction
    ck, cp, cs = _once(memo, _kernel, controller)
    model_mass = getattr(controller, "mass", getattr(controller, "m_ff", plant.mass)) or plant.mass
    ob, obs = observer_kernel(model_mass, getattr(controller, "damping", 0.0), observer_bandwidth_hz)
    rp, rs = (None, None) if repetitive is None else _once(memo, _kernel, repetitive)
    lp, ls = (None, None) if loop is None else _once(memo, _loop_kernel, loop, int(substeps))
    args = (fk, fp, fs, ck, cp, cs, ob, obs, *plant_values, float(sample_time), int(substeps), r, vr, ar, ff, fe, yn,
            float(encoder_resolution), float(x0), rp, rs, lp, ls, float(command_scale))
    # Made as a tuple (the named tuple's own constructor is a Python function: it counts for short runs).
    return tuple.__new__(_Call, (args, r, fe, None if loop is None else float(loop.drive_gain), outputs))


def simulate_interleaved(runs: Sequence[Mapping[str, Any]], backend: str = "auto",
                         out: Sequence[NDArray[np.float64]] | None = None) -> list[ClosedLoopResponse]:
    """Several independent runs stepped together in one compiled loop (a batch's inner call).

    One axis is a serial chain (controller, plant, friction, next sample) that leaves most of
    a core's pipeline idle; runs stepped in turn are independent chains the core overlaps, and
    consecutive runs of one structure step as the lanes of vectors (eight in a 512-bit loop
    where the CPU has AVX-512, else four in 256-bit ones, 3 or 5-7 runs padded; see
    :meth:`~ident.kernels.native.KernelLibrary.simulate_many`): four take about half the time
    of four runs alone. Each run gives exactly the numbers it gives alone in :func:`simulate_closed_loop`
    (bit for bit, with any neighbours: nothing is shared between them).

    Parameters
    ----------
    runs : sequence of mapping
        The keyword arguments of :func:`simulate_closed_loop` (without ``backend``), one
        mapping per run; at most :data:`ident.kernels.native.MAX_LANES` runs. They may
        differ in every argument (``signals`` included); runs of equal length and cost gain the most.
    backend : {"auto", "python", "c"}
        As :func:`simulate_closed_loop`; the Python backend runs them one after the other.
    out : sequence of ndarray, optional
        With the compiled backend, a buffer per run for its samples (shape
        ``(many_rows(..., output_mask(signals)), n)`` of :meth:`~ident.kernels.native.KernelLibrary.simulate_many`;
        the responses are views of it): reused buffers spare the page faults of fresh
        memory. Default: new ones.

    Returns
    -------
    list of ClosedLoopResponse
        In the order of ``runs``.

    Examples
    --------
    >>> from ident.models import GMS
    >>> plant = AxisPlant(friction=GMS())
    >>> r = 1e-3 * np.minimum(np.arange(0, 0.2, 1e-4) / 0.05, 1.0)
    >>> runs = [dict(plant=plant, controller=PIDController.from_bandwidth(20.0, bw), reference=r, sample_time=1e-4,
    ...              substeps=1) for bw in (20.0, 40.0)]
    >>> together = simulate_interleaved(runs)
    >>> all(np.array_equal(a.position, simulate_closed_loop(**b).position) for a, b in zip(together, runs))
    True
    """
    responses = _run_calls([_prepare(**{"backend": backend, **_DEFAULTS, **run}) for run in runs], backend, out)
    for response in responses:
        warn_diverged(response)
    return responses


def _run_calls(calls: Sequence[_Call], backend: str, out: Sequence[NDArray[np.float64]] | None = None
               ) -> list[ClosedLoopResponse]:
    """Checked runs on the compiled loop (:func:`_run_compiled`), or one by one on the Python reference."""
    lib = None if backend == "python" else native.load(required=backend == "c")
    if lib is None:
        return [call.run_python() for call in calls]
    return _run_compiled(calls, lib, out)


def _run_compiled(calls: Sequence[_Call], lib: native.KernelLibrary,
                  out: Sequence[NDArray[np.float64]] | None = None,
                  shared: dict[Any, Any] | None = None) -> list[ClosedLoopResponse]:
    """Checked runs on the compiled loop, up to :data:`~ident.kernels.native.MAX_LANES` at a time (one C
    call each: t, the default feedforward signals and the loop); ``shared``: the dict of
    :func:`_prepare` (:func:`~ident.kernels.native.prepare_run` keeps what the runs share there too)."""
    done: list[ClosedLoopResponse] = []
    for start in range(0, len(calls), native.MAX_LANES):
        group = calls[start:start + native.MAX_LANES]
        bufs = None if out is None else out[start:start + native.MAX_LANES]
        runs = [native.prepare_run(*c.args, shared=shared) for c in group]
        filled = lib.simulate_many(runs, bufs, [c.outputs for c in group], exact=True)
        done += [call.response(buf) for call, buf in zip(group, filled)]
    return done


_DEFAULTS: dict[str, Any] = {
    name: p.default for name, p in inspect.signature(simulate_closed_loop).parameters.items()
    if p.default is not inspect.Parameter.empty and name != "backend"
}
"""Defaults of :func:`simulate_closed_loop`'s optional arguments (one place: its signature)."""


def loop_kernel(drive_gain: float, saturation: float, delay: int, taps: list[float],
                lag_substeps: int = 0) -> tuple[list[float], list[float]]:
    """Kernel form ``(lp, ls)`` of the loop properties of :func:`run_loop`.

    ``lp = [drive_gain, saturation, delay, lag_substeps, L, taps...]`` (``delay`` whole samples
    of the delay line, then ``lag_substeps`` sub-steps of each sample during which the previous
    command still acts; ``L`` FIR taps on the position the controller reads, newest first);
    ``ls = [first, index, previous command, history (L - 1), delay line (delay)]``.

    Examples
    --------
    >>> loop_kernel(35.0, 10.0, 1, [1.0])
    ([35.0, 10.0, 1.0, 0.0, 1.0, 1.0], [1.0, 0.0, 0.0, 0.0])
    """
    lp = [float(drive_gain), float(saturation), float(delay), float(lag_substeps), float(len(taps)),
          *[float(t) for t in taps]]
    return lp, [1.0, 0.0, 0.0] + [0.0] * (len(taps) - 1) + [0.0] * int(delay)


def static_exact_step(p: list[float], x: float, v: float, force: float, inv_m: float, damping: float,
                      h: float) -> tuple[float, float]:
    """Advance ``mass a = force - s(v) - c v`` over ``h`` exactly for a constant level ``s``.

    The static map's level ``s`` (Stribeck part, taken at the step's start; ``F_s`` at
    break-away) and its viscous coefficient plus the plant damping ``c`` give a linear ODE
    solved in closed form; at a zero crossing of the velocity the axis sticks while
    ``|force|`` stays within the static level, else it slides on in the other direction.
    Exact for Coulomb-viscous friction with a piecewise-constant force; first order in ``h``
    for the Stribeck part.

    Examples
    --------
    >>> p = [10.0, 10.0, 1.0, 1.0, 0.0] * 2
    >>> x, v = static_exact_step(p, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0)  # decelerates at 10 m/s^2, stops at 0.1 s
    >>> round(x, 12), v
    (0.05, 0.0)
    """
    rem = h
    while rem > 0.0:
        if v == 0.0:
            if force > p[1]:
                d = 1.0
            elif force < -p[6]:
                d = -1.0
            else:
                return x, 0.0
            s = d * (p[1] if d > 0.0 else p[6])
        else:
            d = 1.0 if v > 0.0 else -1.0
            s = kernels.stribeck_level(p, v)
        c = (p[4] if d > 0.0 else p[9]) + damping
        a0 = (force - s - c * v) * inv_m
        lam = c * inv_m
        z = lam * rem
        phi1 = rem if lam == 0.0 else -math.expm1(-z) / lam
        vn = v + a0 * phi1
        if vn * d > 0.0:
            phi2 = 0.5 * rem * rem if lam == 0.0 else (rem - phi1) / lam
            return x + v * rem + a0 * phi2, vn
        # The velocity reaches zero inside the step, at tc.
        tc = -v / a0 if lam == 0.0 else -math.log1p(lam * v / a0) / lam
        tc = rem if not tc < rem else tc
        p1 = tc if lam == 0.0 else -math.expm1(-lam * tc) / lam
        phi2 = 0.5 * tc * tc if lam == 0.0 else (tc - p1) / lam
        x = x + v * tc + a0 * phi2
        v = 0.0
        rem = rem - tc
    return x, v


def run_loop(
    fk: int, fp: list[float], fs: list[float],
    ck: int, cp: list[float], cs: list[float],
    lp: list[float], ls: list[float],
    mass: float, damping: float, Ts: float, substeps: int,
    r: list[float], v_ref: list[float], a_ref: list[float], f_sub: list[float], x0: float,
    out_x: list[float], out_y: list[float], out_v: list[float], out_u: list[float], out_f: list[float],
) -> None:
    """Plain-Python kernel of a measured experiment's loop (reference backend of the replay).

    Per sample: the controller reads the position through the FIR of the loop
    (``lp``, :func:`loop_kernel`), its command goes through the delay line and the
    saturation (command units) and acts after the first ``lag_substeps`` sub-steps (the
    previous command acts until then: a delay of a fraction of a sample), the drive gain
    makes it a force, and the force of
    ``f_sub`` (one value per sub-step, [N]: disturbances added after the saturation,
    a plant offset) is added. The plant ``mass a = force - damping v - F`` is advanced
    by ``substeps`` steps: exactly (:func:`static_exact_step`) for a static map, by
    semi-implicit Euler with the friction kernel otherwise. Outputs per sample (at its
    start): position, position the controller read, velocity, command after delay and
    saturation, friction force.

    It is :func:`run_closed_loop` with the loop properties, no encoder noise, no
    observer, no force limit before the command's and the added force per sub-step.
    """
    ob, obs = observer_kernel(mass, damping, 0.0)
    run_closed_loop(fk, fp, fs, ck, cp, cs, ob, obs, mass, damping, math.inf, Ts, substeps, r, v_ref, a_ref,
                    None, f_sub, None, 0.0, x0, out_x, out_y, out_v, out_u, out_f, lp=lp, ls=ls,
                    per_substep=True, exact=True)
