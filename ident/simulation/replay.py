"""Simulate a measured experiment's loop: controller, loop properties and plant with offset.

The loop of a real drive differs from the circle test's: the controller commands a drive
(volts, amperes) through a gain, the command saturates in its own units, a computational
delay holds it back a few samples, the controller may read the position through a filter,
and disturbances (force pulses, say) enter after the saturation. :func:`simulate_loop` runs
that loop on the kernel :func:`ident.simulation.engine.run_loop` (plain Python) or its
compiled twin ``ident_loop`` of ``ckernel.c`` (the same numbers, to rounding).

The plant step is exact for static maps by default (:data:`INTEGRATORS`); a fixed-step explicit
Runge-Kutta method can be named instead, to reproduce a simulation that integrated the plant
that way (a static map's sign term with ``sign(0) = 0``, as a fixed-step solver sees it).
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ident.control import CONTROL_STEPS
from ident.errors import InputError
from ident.kernels import friction as kernels
from ident.kernels import native
from ident.kernels.layout import controller_sizes, friction_sizes
from ident.models.plant import AxisPlant
from ident.models.position import at_position
from ident.simulation.engine import check_run, loop_kernel, run_loop

#: Fixed-step explicit Runge-Kutta tableaus ``(A, b, c)`` of the plant step (``"exact"``: the
#: closed-form step of a static map, semi-implicit Euler for dynamic models). ``dormand-prince``
#: is the fifth-order solution of the Dormand-Prince pair (MATLAB's ode45 when its step is
#: bounded by a fixed maximum it always reaches), ``bogacki-shampine`` the third-order one
#: (ode3), ``rk4`` the classical fourth-order method (ode4), ``euler`` explicit Euler (ode1).
RK_TABLEAUS: dict[str, tuple[tuple[tuple[float, ...], ...], tuple[float, ...], tuple[float, ...]]] = {
    "euler": (((),), (1.0,), (0.0,)),
    "heun": (((), (1.0,)), (0.5, 0.5), (0.0, 1.0)),
    "bogacki-shampine": (((), (0.5,), (0.0, 0.75), (2 / 9, 1 / 3, 4 / 9)), (2 / 9, 1 / 3, 4 / 9, 0.0),
                         (0.0, 0.5, 0.75, 1.0)),
    "rk4": (((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)), (1 / 6, 1 / 3, 1 / 3, 1 / 6), (0.0, 0.5, 0.5, 1.0)),
    "dormand-prince": (((), (1 / 5,), (3 / 40, 9 / 40), (44 / 45, -56 / 15, 32 / 9),
                        (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
                        (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
                        (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)),
                       (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0),
                       (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0)),
}
#: Plant integrators of :func:`simulate_loop`.
INTEGRATORS = ("exact", *RK_TABLEAUS)


def integrator_nodes(integrator: str) -> tuple[float, ...]:
    """Times of the stages of one plant step, as fractions of the step (``(0.5,)`` for ``exact``).

    Examples
    --------
    >>> integrator_nodes("rk4")
    (0.0, 0.5, 0.5, 1.0)
    """
    if integrator not in INTEGRATORS:
        raise InputError(f"The 'integrator' parameter must be one of {', '.join(INTEGRATORS)}. "
                         f"Got {integrator!r} instead.")
    return (0.5,) if integrator == "exact" else RK_TABLEAUS[integrator][2]


@dataclass(frozen=True)
class LoopProperties:
    """Properties of a loop that apply to any controller.

    Attributes
    ----------
    drive_gain : float
        Force per command unit [N/cmd] (``gtau`` of the EMPS, 35.15 N/V).
    saturation : float
        Command limit ``|u| <= saturation`` [cmd] (``inf``: none).
    delay : float
        Computational delay [samples]: the command of sample ``k`` acts from ``k + delay``; a
        fraction of a sample is a number of plant sub-steps (``delay * substeps`` must then be
        whole for the fraction).
    measurement_filter : tuple of float
        FIR taps on the position the controller reads, newest sample first (``(1.0,)``: none).

    Examples
    --------
    >>> LoopProperties(35.15, 10.0, 1.25).kernel(4)[0]
    [35.15, 10.0, 1.0, 1.0, 1.0, 1.0]
    """

    drive_gain: float = 1.0
    saturation: float = math.inf
    delay: float = 0
    measurement_filter: tuple[float, ...] = field(default=(1.0,))

    def __post_init__(self) -> None:
        if not (math.isfinite(self.drive_gain) and self.drive_gain > 0):
            raise InputError(f"The 'drive_gain' parameter must be a positive number. Got {self.drive_gain!r} instead.")
        if not self.saturation > 0:
            raise InputError(f"The 'saturation' parameter must be > 0. Got {self.saturation!r} instead.")
        if isinstance(self.delay, bool) or not (math.isfinite(self.delay) and self.delay >= 0):
            raise InputError(f"The 'delay' parameter must be a number >= 0 [samples]. Got {self.delay!r} instead.")
        taps = self.measurement_filter
        if not taps or not all(math.isfinite(t) for t in taps):
            raise InputError(f"The 'measurement_filter' parameter must be finite FIR taps. Got {taps!r} instead.")

    def kernel(self, substeps: int = 1) -> tuple[list[float], list[float]]:
        """``(lp, ls)`` of :func:`ident.simulation.engine.loop_kernel` for ``substeps`` plant steps a sample."""
        whole = math.floor(self.delay)
        lag = (self.delay - whole) * substeps
        if abs(lag - round(lag)) > 1e-9:
            raise InputError(f"The 'substeps' parameter ({substeps}) must make the fraction of the delay "
                             f"({self.delay - whole:g} samples) whole sub-steps.")
        return loop_kernel(self.drive_gain, self.saturation, whole, list(self.measurement_filter), round(lag))


@dataclass(frozen=True)
class LoopResponse:
    """Samples of a loop simulation (values at the start of each controller sample).

    Attributes
    ----------
    t : ndarray
        Time of the controller samples [s].
    reference : ndarray
        Position reference [m].
    position, velocity, acceleration : ndarray
        Plant states [m], [m/s], [m/s^2] (acceleration from the plant equation).
    controller_position : ndarray
        Position the controller read (after the measurement filter) [m].
    command : ndarray
        Command after delay and saturation [cmd].
    force : ndarray
        Motor force: drive gain times the command plus the added disturbance [N].
    friction : ndarray
        Friction force [N].
    """

    t: NDArray[np.float64]
    reference: NDArray[np.float64]
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    controller_position: NDArray[np.float64]
    command: NDArray[np.float64]
    force: NDArray[np.float64]
    friction: NDArray[np.float64]


def _compiled_loop(lib: native.KernelLibrary, fk: int, fp: list[float], fs: list[float], ck: int, cp: list[float],
                   cs: list[float], lp: list[float], ls: list[float], mass: float, damping: float, Ts: float,
                   substeps: int, r: NDArray[np.float64], vr: NDArray[np.float64], ar: NDArray[np.float64],
                   f_sub: NDArray[np.float64], x0: float) -> NDArray[np.float64]:
    fn = lib.cdll.ident_loop
    P, D, I32 = ctypes.c_void_p, ctypes.c_double, ctypes.c_int
    fn.restype = I32
    fn.argtypes = [I32, P, P, I32, P, P, P, P, D, D, D, I32, ctypes.c_int64, P, P, P, P, D, P]
    vectors = [np.array(vec or [0.0], dtype=np.float64) for vec in (fp, fs, cp, cs, lp, ls)]
    signals = [np.ascontiguousarray(a, dtype=np.float64) for a in (r, vr, ar, f_sub)]
    n = len(r)
    out = np.empty(5 * n)
    addr = [a.__array_interface__["data"][0] for a in (*vectors, *signals, out)]
    rc = fn(fk, addr[0], addr[1], ck, addr[2], addr[3], addr[4], addr[5], mass, damping, Ts, substeps, n,
            addr[6], addr[7], addr[8], addr[9], x0, addr[10])
    if rc != 0:
        raise InputError(f"unknown friction kind {fk!r} or controller kind {ck!r}")
    return out.reshape(5, n)


def _rk_loop(method: str, fp: list[float], ck: int, cp: list[float], cs: list[float], lp: list[float],
             mass: float, damping: float, Ts: float, substeps: int, r: NDArray[np.float64],
             vr: NDArray[np.float64], ar: NDArray[np.float64], f_stage: NDArray[np.float64],
             x0: float) -> NDArray[np.float64]:
    """The loop of :func:`ident.simulation.engine.run_loop` with a fixed-step Runge-Kutta plant step.

    A static map only (no friction state): ``mass a = force - F(v) - damping v`` with the map's
    sign term ``sign(0) = 0``; ``f_stage`` holds the added force at every stage of every step,
    flattened from shape ``(n, substeps, stages)``. Outputs as ``run_loop``'s (rows x, y, v, u, F).

    For a map with one level per direction (``F_s = F_c``: Coulomb and viscous) the plant is
    linear while the velocity keeps its sign; a sample whose velocity cannot reach zero within
    it (``|v| > 2 Ts |a|max``) takes the closed-form step with each step's force averaged by the
    tableau's weights, which the Runge-Kutta step equals there to its own accuracy (a relative
    difference of order ``(h damping / mass)^5``; for a force varying within the step, of the
    order of its change over the step times ``h damping / mass``); samples near a zero velocity
    take the stages.
    """
    A, b, c = RK_TABLEAUS[method]
    stages = len(c)
    control_step = CONTROL_STEPS[ck]
    friction = kernels.STEPS[kernels.STATIC]
    gain, u_sat, n_delay, lag, n_taps = lp[0], lp[1], int(lp[2]), int(lp[3]), int(lp[4])
    taps = lp[5:5 + n_taps]
    h = Ts / substeps
    ha = [[h * a for a in row] for row in A]
    hb = [h * w for w in b]
    inv_m = 1.0 / mass
    n = len(r)
    out = np.empty((5, n))
    hist = [x0] * (n_taps - 1)
    line = [0.0] * n_delay
    rl, vl, al, fl = r.tolist(), vr.tolist(), ar.tolist(), f_stage.tolist()
    x, v, u_prev = x0, 0.0, 0.0
    kv = [0.0] * stages
    vs = [0.0] * stages
    empty: list[float] = []
    linear = fp[0] == fp[1] and fp[5] == fp[6]
    level = max(abs(fp[0]), abs(fp[5]))
    slope = max(abs(fp[4]), abs(fp[9])) + abs(damping)
    f_abs = np.abs(f_stage).reshape(n, -1).max(axis=1).tolist()
    f_mean = (f_stage.reshape(n * substeps, stages) @ np.asarray(b)).tolist()
    # Closed form of mass a = force - level - c v over h, per direction: exp(-beta h), (1 - exp(-beta h)) / beta.
    closed = []
    for lev, visc in ((fp[0], fp[4] + damping), (-fp[5], fp[9] + damping)):
        beta = visc * inv_m
        e = math.exp(-beta * h)
        closed.append((e, (1.0 - e) / beta if beta > 0.0 else h, lev, beta))
    for k in range(n):
        y = taps[0] * x
        for i in range(1, n_taps):
            y += taps[i] * hist[i - 1]
        if n_taps > 1:
            hist = [x, *hist[:-1]]
        u = control_step(cp, cs, rl[k], vl[k], al[k], y, 0.0, Ts)
        if n_delay > 0:
            j = k % n_delay
            u, line[j] = line[j], u
        u = min(max(u, -u_sat), u_sat)
        out[0, k], out[1, k], out[2, k], out[3, k] = x, y, v, u
        out[4, k] = friction(fp, empty, v, h)
        force_prev, force = gain * u_prev, gain * u
        u_prev = u
        base = k * substeps * stages
        reach = 2.0 * Ts * (max(abs(force_prev), abs(force)) + f_abs[k] + level + slope * abs(v)) * inv_m
        if linear and abs(v) > reach:
            e, r1, lev, beta = closed[0] if v > 0.0 else closed[1]
            for i in range(substeps):
                g = ((force_prev if i < lag else force) + f_mean[k * substeps + i] - lev) * inv_m
                if beta > 0.0:
                    vinf = g / beta
                    x += vinf * h + (v - vinf) * r1
                    v = vinf + (v - vinf) * e
                else:
                    x += v * h + 0.5 * g * h * h
                    v += g * h
            continue
        for i in range(substeps):
            fi = force_prev if i < lag else force
            at = base + i * stages
            for st in range(stages):
                vj = v
                row = ha[st]
                for q in range(len(row)):
                    vj += row[q] * kv[q]
                vs[st] = vj
                kv[st] = (fi + fl[at + st] - friction(fp, empty, vj, h) - damping * vj) * inv_m
            dx = dv = 0.0
            for st in range(stages):
                dx += hb[st] * vs[st]
                dv += hb[st] * kv[st]
            x += dx
            v += dv
    return out


def simulate_loop(
    plant: AxisPlant,
    controller: object,
    reference: ArrayLike,
    sample_time: float,
    loop: LoopProperties,
    substeps: int = 10,
    added_force: ArrayLike | None = None,
    added_force_substeps: ArrayLike | None = None,
    offset: float = 0.0,
    reference_velocity: ArrayLike | None = None,
    reference_acceleration: ArrayLike | None = None,
    x0: float = 0.0,
    backend: str = "auto",
    integrator: str = "exact",
) -> LoopResponse:
    """Run a measured experiment's loop on a sampled reference.

    Parameters
    ----------
    plant : AxisPlant
        Mass [kg], damping [N s/m] and friction (its force limit is not used: the loop
        saturates the command).
    controller : object
        Any registered controller (``controller.kernel()``), in command units.
    reference : array_like
        Position reference at each controller sample [m].
    sample_time : float
        Controller sample time [s].
    loop : LoopProperties
        Drive gain, saturation, delay, measurement filter.
    substeps : int
        Plant steps per sample.
    added_force : array_like, optional
        Force added after the saturation at each sample instant [N] (for the logged force
        and acceleration).
    added_force_substeps : array_like, optional
        The same force over the sub-steps, shape ``(n, substeps)`` (each sub-step's mean,
        e.g. at its midpoint) [N], or ``(n, substeps, stages)`` at the stage times of a
        Runge-Kutta ``integrator`` (:func:`integrator_nodes`); default: ``added_force`` held
        over the sample.
    offset : float
        Constant force offset of the plant, ``mass a = force - F - offset`` [N].
    reference_velocity, reference_acceleration : array_like, optional
        Feedforward signals [m/s], [m/s^2]; default central differences of ``reference``.
    x0 : float
        Initial position [m].
    backend : {"auto", "python", "c"}
        As :func:`ident.simulation.engine.simulate_closed_loop` (``exact`` integrator only).
    integrator : str
        Plant step (:data:`INTEGRATORS`): ``"exact"`` (the closed-form step of a static map,
        semi-implicit Euler for dynamic models), or a fixed-step explicit Runge-Kutta method
        of :data:`RK_TABLEAUS` with ``substeps`` steps per sample (static maps only; plain
        Python, about 1 s per 10^5 steps of ``dormand-prince``).

    Returns
    -------
    LoopResponse

    Examples
    --------
    >>> from ident.control.emps import EMPSController
    >>> from ident.models import CoulombViscous
    >>> plant = AxisPlant(mass=95.0, friction=CoulombViscous(20.0, 200.0))
    >>> r = np.minimum(np.arange(2000) * 1e-3, 0.5) * 0.02
    >>> res = simulate_loop(plant, EMPSController(), r, 1e-3, LoopProperties(35.15, 10.0, 1))
    >>> bool(abs(res.position[-1] - 0.01) < 1e-4)
    True
    >>> ref = simulate_loop(plant, EMPSController(), r, 1e-3, LoopProperties(35.15, 10.0, 1), backend="python")
    >>> bool(np.allclose(ref.position, res.position, rtol=1e-12, atol=1e-15))
    True
    >>> rk = simulate_loop(plant, EMPSController(), r, 1e-3, LoopProperties(35.15, 10.0, 1), substeps=4,
    ...                    integrator="rk4")
    >>> bool(np.max(np.abs(rk.position[:500] - res.position[:500])) < 1e-7)  # the same motion
    True
    >>> # The exact step sticks short of the reference; rk4's sign term chatters and the axis creeps on.
    >>> print(f"{res.position[-1] - 0.01:.1e} {abs(rk.position[-1] - 0.01) < 1e-12}")
    -3.6e-06 True
    """
    r = check_run(plant, reference, sample_time, substeps, backend)
    n = len(r)
    if math.floor(loop.delay) >= n:
        raise InputError(f"The 'delay' parameter ({loop.delay} samples) must be shorter than the record ({n} samples).")
    substeps = int(substeps)
    fa = np.zeros(n) if added_force is None else np.asarray(added_force, dtype=float)
    if fa.shape != (n,):
        raise InputError(f"added_force must have the length of reference ({n}); got shape {fa.shape}")
    stages = len(integrator_nodes(integrator))
    if added_force_substeps is None:
        fsub = np.repeat(fa[:, None], substeps, axis=1)
    else:
        fsub = np.asarray(added_force_substeps, dtype=float)
        if fsub.shape not in ((n, substeps), (n, substeps, stages)):
            raise InputError(f"added_force_substeps must have shape {(n, substeps)} or {(n, substeps, stages)}; "
                             f"got {fsub.shape}")
    if integrator != "exact" and fsub.ndim == 2:
        fsub = np.repeat(fsub[:, :, None], stages, axis=2)
    elif integrator == "exact" and fsub.ndim == 3:
        fsub = fsub.mean(axis=2)
    fsub = np.ascontiguousarray((fsub - offset).ravel())
    vr = np.gradient(r, sample_time) if reference_velocity is None else np.asarray(reference_velocity, dtype=float)
    ar = np.gradient(vr, sample_time) if reference_acceleration is None else np.asarray(reference_acceleration,
                                                                                         dtype=float)
    # A position force starts at the plant's initial position, not at x = 0.
    fk, fp, fs = at_position(plant.friction, x0).kernel()
    ck, cp, cs = controller.kernel()  # type: ignore[attr-defined]
    if (len(fp), len(fs)) != friction_sizes(fk, fp) or (len(cp), len(cs)) != controller_sizes(ck):
        raise InputError("malformed friction or controller kernel vectors")
    lp, ls = loop.kernel(substeps)
    args = (float(plant.mass), float(plant.damping), float(sample_time), substeps)
    if integrator != "exact":
        if fk != kernels.STATIC:
            raise InputError(f"The 'integrator' {integrator!r} needs a static friction map (no state, no position "
                             f"force); use 'exact' for {type(plant.friction).__name__}.")
        x, y, v, u, f = _rk_loop(integrator, fp, ck, cp, cs, lp, *args, r, vr, ar, fsub, float(x0))
    elif (lib := None if backend == "python" else native.load(required=backend == "c")) is not None:
        x, y, v, u, f = _compiled_loop(lib, fk, fp, fs, ck, cp, cs, lp, ls, *args, r, vr, ar, fsub, float(x0))
    else:
        outs = [[0.0] * n for _ in range(5)]
        run_loop(fk, fp, fs, ck, cp, cs, lp, ls, *args, r.tolist(), vr.tolist(), ar.tolist(), fsub.tolist(),
                 float(x0), *outs)
        x, y, v, u, f = (np.array(o) for o in outs)
    force = loop.drive_gain * u + fa
    # The force acting at each sample instant: the previous command's while a fraction of a delay runs.
    acting = force if lp[3] == 0 else loop.drive_gain * np.r_[0.0, u[:-1]] + fa
    accel = (acting - offset - f - plant.damping * v) / plant.mass
    t = np.arange(n, dtype=np.float64) * sample_time
    return LoopResponse(t=t, reference=r, position=x, velocity=v, acceleration=accel,
                        controller_position=y, command=u, force=force, friction=f)
