"""A friction model as dependency-free C99 for a real-time target (a ``.h`` and a ``.c``).

The generated source is not a new transcription of the equations: it embeds, verbatim, the
friction part of the compiled backend's C source (``ident/kernels/ckernel.c``, the kernels
the simulation engine runs, which keep the operation order of the plain-Python kernels of
:mod:`ident.kernels.friction`), with the kind numbers of :mod:`ident.kernels.layout`, the
model's kernel parameters as ``static const`` data and a three-function interface:

.. code-block:: c

    ident_friction_state s;                 /* fixed size, no allocation */
    ident_friction_init(&s);                /* at rest, no pre-sliding memory */
    double F = ident_friction_step(&s, v, dt);   /* friction [N] after dt [s] at v [m/s] */

so a step gives the numbers of the model's ``step`` and ``simulate_velocity`` (the same
kernel). It needs ``<math.h>`` only: the Stribeck level and the GMS relaxation factor use the
kernel's own ``exp`` and ``pow`` (IEEE operations, inline), so a step of a static map or a GMS calls
no library function; Dahl calls ``pow`` and ``exp``, LuGre's relaxation ``exp``, the bristle model
``fmod``, a position force ``sin``; the set-up ``log``, ``pow``, ``fmin`` and ``nextafter``. Compile
without ``-ffast-math`` and, for bit-identical numbers, with ``-ffp-contract=off``.

A model of a rotary axis (``axis="rotary"``) gives the same code; every unit in the comments
is the joint's (velocity [rad/s], friction torque [N m], angle [rad]: :mod:`ident.units`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from ident.errors import InputError
from ident.kernels import native
from ident.kernels.layout import (
    FRICTION,
    POSITION_HEADER,
    STATIC_BLOCK,
    c_header,
    friction_layout,
    friction_sizes,
)
from ident.models import FrictionModel
from ident.models.parameters import ParameterSpec, spec_by_name
from ident.models.position import split_position
from ident.models.registry import parameter_specs
from ident.units import axis_line, unit_system

HEADER_NAME = "ident_friction.h"
"""File name of the generated header."""
SOURCE_NAME = "ident_friction.c"
"""File name of the generated source."""

EXPORT_KINDS = ("static", "dahl", "lugre", "maxwell-slip", "gms", "bristle", "position")
"""Kernel kinds :func:`export_c` knows. Each is driven by velocity alone: ``position`` (a friction
model with a position force) integrates the position in its state from the initial one."""

_SECTION_START = "/* ---- friction kernels"
_SECTION_END = "/* ---- controllers"


@dataclass(frozen=True)
class StepCost:
    """Worst-case work of one step, counted on the embedded kernel.

    Attributes
    ----------
    flops : int
        Floating-point operations and comparisons (``+ - * /``, ``fabs``, ``<``, ``==``...).
    libm : int
        Calls of the C library's ``exp``, ``pow``, ``fmod`` or ``sin`` (the kernel's own ``exp``
        and ``pow`` count as operations).
    """

    flops: int
    libm: int

    def cycles(self) -> int:
        """Cycle bound estimate [cycles]: 4 per operation, 150 per libm call.

        4 cycles is the latency of a double add or multiply on current x86-64 and ARM cores
        (a division counts as about 4 of them, which the per-operation margin covers in the
        kernels' mix); 150 cycles bounds a C library's ``exp``, ``pow`` or ``sin`` (typically 20-60).
        ``fmod`` (bristle model) takes longer when the step is many ``delta_s`` long.
        """
        return 4 * self.flops + 150 * self.libm


OWN_FUNCTION_OPERATIONS = {"exp": 36, "exp_near0": 38, "pow": 80}
"""Operations (``+ - * /``, ``fabs``, comparisons, bit operations) on the longest path of the
kernel's own ``ident_exp`` (beyond ``|x| = 708``: two scale factors), ``ident_exp_near0`` (an
argument beyond 1/16: the reduction and ``ident_exp``) and ``ident_pow`` (``log`` and ``exp``),
counted from ``ident/kernels/ckernel.c``."""


def step_cost(kind: str, n: int) -> StepCost:
    """Worst-case operation count of one step of kernel ``kind`` with ``n`` elements.

    Counted along the longest path of the C kernel (negative velocity, ``delta`` neither 1
    nor 2, every element on its longer branch, the own functions on their longer branches:
    :data:`OWN_FUNCTION_OPERATIONS`); loops run exactly ``n`` times.

    Examples
    --------
    >>> step_cost("gms", 4)
    StepCost(flops=225, libm=0)
    """
    own = OWN_FUNCTION_OPERATIONS
    # stribeck_level: 5 comparisons, 8 operations, the own pow and exp
    stribeck, viscous = 13 + own["pow"] + own["exp"], 2
    costs = {
        "static": (stribeck + viscous + 1, 0),
        "dahl": (28, 2),
        "lugre": (1 + stribeck + 4 + 1 + 5 + 6 + viscous, 1),
        "maxwell-slip": (1 + 6 * n + viscous + 1, 0),
        "gms": (1 + stribeck + 2 + 4 + 12 * n + viscous + 1 + own["exp_near0"], 0),
        "bristle": (1 + 4 * n + 1 + viscous + 1, n),
    }
    flops, libm = costs[kind]
    return StepCost(flops=flops, libm=libm)


def _position_declarations(axis: str = "linear") -> list[str]:
    """Declarations of a position model's two more functions, their comments in the axis' units.

    Examples
    --------
    >>> _position_declarations("rotary")[0]
    '/* The model has an angle-dependent torque g(x): the state carries the angle [rad], which'
    """
    u = unit_system(axis)
    rotary = axis != "linear"
    what = "an angle-dependent torque" if rotary else "a position force"
    place = "angle" if rotary else "position"
    force = "torque" if rotary else "force"
    return [
        f"/* The model has {what} g(x): the state carries the {place} [{u.position}], which",
        " * ident_friction_step integrates from the velocity. Set it once after init to where the",
        f" * axis is; or drive the model by the measured {place} instead of the velocity. */",
        "void ident_friction_set_position(ident_friction_state *s, double position);",
        "",
        f"/* Advance to the measured {place} [{u.position}] over dt [s] (velocity (position - previous) / dt,",
        f" * 0 when dt is 0); friction {force} with g at that {place} [{u.force}]. */",
        "double ident_friction_step_position(ident_friction_state *s, double position, double dt);",
        "",
    ]


def _axis_units(text: str, axis: str) -> str:
    """``text`` (C) with each bracketed unit after a space (``speeds ... [m/s]``; not an index
    such as ``q[m]``) in the axis kind's unit of the same dimension (:func:`ident.units.render_unit`).

    Examples
    --------
    >>> _axis_units("return q[m]; /* speed [m/s], range [-1, 1] */", "rotary")
    'return q[m]; /* speed [rad/s], range [-1, 1] */'
    """
    if axis == "linear":
        return text
    table = unit_system(axis).table
    return re.sub(r"(?<= )\[([^\]\n]+)\]", lambda m: f"[{table.get(m.group(1), m.group(1))}]", text)


_POSITION_DEFINITIONS = [
    "void ident_friction_set_position(ident_friction_state *s, double position)",
    "{",
    "    s->state[0] = position;",
    "}",
    "",
    "double ident_friction_step_position(ident_friction_state *s, double position, double dt)",
    "{",
    "    const double velocity = dt > 0.0 ? (position - s->state[0]) / dt : 0.0;",
    "    s->state[0] = position - velocity * dt; /* the step then lands on position (to rounding) */",
    "    return ident_friction_step(s, velocity, dt);",
    "}",
    "",
]


def element_count(kind: int, p: Sequence[float]) -> tuple[str, int]:
    """``(kernel name, element count)`` of the friction model a step runs over its elements: for
    a model with a position force (kind ``position``) the inner model's, whose parameters start
    at :data:`~ident.kernels.layout.POSITION_HEADER`; 0 for a kernel without elements.

    Examples
    --------
    >>> from ident.models import GMS, PeriodicForce, PositionDependent
    >>> kind, p, _ = PositionDependent(GMS(), PeriodicForce()).kernel()
    >>> element_count(kind, p)
    ('gms', 4)
    """
    layout = friction_layout(kind)
    if layout.name == "position":
        layout, p = friction_layout(int(p[STATIC_BLOCK])), p[POSITION_HEADER:]
    return layout.name, int(p[layout.count_index]) if layout.count_index is not None else 0


def _position_loop(p: Sequence[float]) -> str:
    """What the position force's ``g(x)`` loops over, for the header: its harmonics, or a binary
    search over its knots (``p`` of a ``position`` kernel).

    Examples
    --------
    >>> from ident.models import GMS, PeriodicForce, PositionDependent
    >>> _position_loop(PositionDependent(GMS(), PeriodicForce()).kernel()[1])
    " and the position force's 1 harmonic(s)"
    """
    form, count = (int(v) for v in p[STATIC_BLOCK + 3:POSITION_HEADER])
    return (f" and the position force's {count} harmonic(s)" if form == 0 else
            f" and a binary search over the position force's {count} knots")


def position_step_cost(p: Sequence[float]) -> StepCost:
    """Worst-case operation count of one step of a ``position`` kernel with parameters ``p``.

    The inner kernel's, plus the position update (2), plus ``g(x)``: per harmonic 4
    operations and one ``sin``; for a table, a binary search over its knots and the cubic.

    Examples
    --------
    >>> from ident.models import PeriodicForce, PositionDependent, Stribeck
    >>> position_step_cost(PositionDependent(Stribeck(), PeriodicForce()).kernel()[1])
    StepCost(flops=138, libm=1)
    """
    form, count = (int(v) for v in p[STATIC_BLOCK + 3:POSITION_HEADER])
    inner, n = element_count(FRICTION["position"].kind, p)
    base = step_cost(inner, n)
    if form == 0:
        return StepCost(flops=base.flops + 2 + 4 * count, libm=base.libm + count)
    search = 3 * max(1, math.ceil(math.log2(max(count, 2))))
    return StepCost(flops=base.flops + 2 + 2 + search + 7, libm=base.libm)


def kernel_section(source: str | None = None) -> str:
    """The friction part of the compiled backend's C source, verbatim.

    It is the kernels' kind enumeration and the text from the ``friction kernels`` banner
    to the ``controllers`` banner of ``ckernel.c``.

    Parameters
    ----------
    source : str, optional
        The C source (default: :func:`ident.kernels.native.source_text`).

    Raises
    ------
    RuntimeError
        When the source no longer has the banners or the enumeration.

    Examples
    --------
    >>> "static inline double gms_core(" in kernel_section()
    True
    """
    text = native.source_text() if source is None else source
    start, end = text.find(_SECTION_START), text.find(_SECTION_END)
    enum = re.search(r"^enum \{\n    STATIC = IDENT_KIND_STATIC.*?^\};\n", text, flags=re.S | re.M)
    if start < 0 or end < start or enum is None:
        raise RuntimeError("ckernel.c: the friction-kernel section (its banners or kind enum) was not found")
    return enum.group(0) + "\n" + text[start:end].rstrip() + "\n"


def _number(value: float) -> str:
    """A double as a C literal that reads back to the same bits (shortest repr)."""
    text = repr(float(value))
    return text if any(c in text for c in ".en") else text + ".0"


def _shown(value: Any) -> str:
    """A parameter's value in the header comment: integers (harmonic numbers) as integers."""
    if isinstance(value, (list, tuple)):
        return ", ".join(_shown(v) for v in value)
    if isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    return _number(value)


def _array(values: list[float], per_line: int = 4) -> str:
    rows = [", ".join(_number(v) for v in values[i : i + per_line]) for i in range(0, len(values), per_line)]
    return ",\n    ".join(rows)


def _comment_lines(parameters: dict[str, Any], own: Sequence[ParameterSpec] = (), axis: str = "linear") -> list[str]:
    """Two lines a parameter: ``name [unit] = value`` and its meaning, the unit and meaning those
    of the model file (the model's ``own`` table first, as a name such as ``k`` differs between
    models).

    Examples
    --------
    >>> from ident.models import GMS
    >>> _comment_lines({"F_c": 20.0}, GMS.PARAMETERS)
    [' *   F_c [N] = 20.0', ' *       Coulomb friction level in gross sliding']
    >>> _comment_lines({"position_harmonic": [1, 2]})[0]
    ' *   position_harmonic [-] = 1, 2'
    """
    lines = []
    for key, value in parameters.items():
        try:
            try:
                spec = spec_by_name(tuple(own), key)
            except KeyError:
                spec = spec_by_name(parameter_specs(), key)
        except KeyError:  # pragma: no cover - every model parameter has a row
            lines.append(f" *   {key} = {_shown(value)}")
            continue
        lines += [f" *   {key} [{spec.unit_for(axis)}] = {_shown(value)}", f" *       {spec.description_for(axis)}"]
    return lines


def stribeck_speeds(model: FrictionModel) -> list[float]:
    """The Stribeck speeds [m/s] of a model's static map: ``v_s``, or ``v_s_pos`` and ``v_s_neg`` of
    a direction-dependent one (none for a map without, such as Coulomb-viscous).

    Examples
    --------
    >>> from ident.models import GMS, AsymmetricStribeck, CoulombViscous, Stribeck
    >>> stribeck_speeds(GMS(static=AsymmetricStribeck(Stribeck(v_s=2e-3), Stribeck(v_s=3e-3))))
    [0.002, 0.003]
    >>> stribeck_speeds(CoulombViscous())
    []
    """
    values = model.static.parameters()
    return [float(values[name]) for name in ("v_s", "v_s_pos", "v_s_neg") if name in values and values[name] > 0]


STEP_STATE = 5
"""Doubles of ``ident_friction_state`` beside the model's state: the speeds where the Stribeck term
is exactly 0 (two) and the last relaxation factor with its level and time step (three)."""


@dataclass(frozen=True)
class ExportResult:
    """Generated C99 of one friction model.

    Attributes
    ----------
    model : str
        Model-file name of the model (``gms``, ``stribeck``...).
    kind : str
        Kernel kind (:data:`ident.kernels.layout.FRICTION`).
    header : str
        Text of ``ident_friction.h``.
    source : str
        Text of ``ident_friction.c``.
    state_size : int
        Doubles of kernel state in ``ident_friction_state`` (at least 1: C has no empty array), beside
        its :data:`STEP_STATE` of the step.
    parameter_count : int
        Doubles of constant parameter data.
    cost : StepCost
        Worst-case operations of one step.
    friction : FrictionModel or None
        The model exported (for :meth:`plot`).
    axis : {"linear", "rotary"}
        Axis kind of the model (:mod:`ident.units`).
    """

    model: str
    kind: str
    header: str
    source: str
    state_size: int
    parameter_count: int
    cost: StepCost
    friction: FrictionModel | None = field(default=None, compare=False, repr=False)
    axis: str = "linear"

    def files(self) -> dict[str, str]:
        """File name -> text of the two generated files."""
        return {HEADER_NAME: self.header, SOURCE_NAME: self.source}

    def report(self) -> str:
        """Summary: model, storage, the step's bound and code size."""
        lines = [
            f"C99 export of model {self.model!r} (kernel {self.kind})",
            f"  state: {self.state_size + STEP_STATE} doubles ({self.state_size} of the model, {STEP_STATE} of the "
            f"step), parameters: {self.parameter_count} doubles (const), no allocation",
            f"  step: at most {self.cost.flops} floating-point operations and {self.cost.libm} libm calls "
            f"(exp, pow, fmod or sin), about {self.cost.cycles()} cycles at most",
            f"  {HEADER_NAME}: {len(self.header.splitlines())} lines, {SOURCE_NAME}: "
            f"{len(self.source.splitlines())} lines",
        ]
        return "\n".join(lines)

    def plot(self, ax: Any = None) -> Any:
        """The friction the exported step returns: against velocity in steady sliding, and along a
        slow displacement cycle over the pre-sliding range (hysteresis), as the simulator's kernel
        computes it (the exported C gives its numbers).

        Parameters
        ----------
        ax : sequence of two matplotlib Axes, optional
            Default: a new figure.

        Returns
        -------
        matplotlib.figure.Figure
            The new figure, or that of ``ax``.

        Raises
        ------
        InputError
            No model kept (a result made without one), or not two Axes.
        """
        import numpy as np

        from ident.plotting import axes_figure

        model = self.friction
        if model is None:
            raise InputError("this export result keeps no model to draw; export_c keeps the one it exports")
        u = unit_system(self.axis)
        fig, grid = axes_figure(ax, 1, 2, size=(10.0, 4.0), need=2,
                                panels="friction against velocity, friction along a displacement cycle")
        left, right = np.asarray(grid).ravel()[:2]
        # Both panels draw the friction model; a position force g(x) (added by the step at the
        # integrated position) would only shift the cycle by g at its start.
        friction, g = split_position(model)
        without = "" if g is None else " (without the position force g(x))"
        speeds = stribeck_speeds(friction)
        v_max = 10.0 * max(speeds) if speeds else 0.01  # ten Stribeck speeds (the larger side's), else 10 mm/s
        v = np.linspace(-v_max, v_max, 801)
        left.plot(1e3 * v, friction.steady_state(v), color="C3", lw=1.2)
        left.axhline(0.0, color="k", lw=0.5)
        left.set(xlabel=f"velocity [{u.render('mm/s')}]", ylabel=f"friction [{u.force}]",
                 title="steady sliding" + without)
        # A cycle over three times the pre-sliding range (the largest element's break-away
        # displacement W_i / k_i, where every element slips; without elements the break-away level
        # over the contact stiffness; 0.1 mm for a static map), slowly: at most a tenth of the
        # (smaller) Stribeck speed, else 0.1 mm/s.
        level = float(np.max(np.abs(friction.steady_state(np.array([-v_max, v_max, 1e-3 * v_max])))))
        stiffness = float(friction.contact_stiffness)
        breaks = [d for d in getattr(friction, "break_displacements", ()) if math.isfinite(d) and d > 0]
        reach = max(breaks) if breaks else (level / stiffness if stiffness > 0 and level > 0 else 0.0)
        amplitude = 3.0 * reach if reach > 0 else 1e-4
        period = 2.0 * math.pi * amplitude / (0.1 * (min(speeds) if speeds else 1e-3))
        t = np.linspace(0.0, 1.25 * period, 5001)
        x = amplitude * np.sin(2.0 * math.pi * t / period)
        right.plot(1e6 * x, friction.simulate_displacement(t, x).force, color="C0", lw=1.0)
        right.axhline(0.0, color="k", lw=0.5)
        right.set(xlabel=f"displacement [{u.render('um')}]", ylabel=f"friction [{u.force}]",
                  title=f"a slow cycle of +-{1e6 * amplitude:.3g} {u.render('um')} from rest" + without)
        for a in (left, right):
            a.grid(True, alpha=0.3)
            a.title.set_fontsize(9)
        if ax is None:
            what = (f"exported {self.model}: the step's friction" if self.kind != "position" else
                    f"exported {self.model} with a position force: the step's friction without g(x)")
            fig.suptitle(what, fontsize=10)
        return fig

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (without the texts)."""
        return {
            "model": self.model, "kind": self.kind, "files": [HEADER_NAME, SOURCE_NAME],
            "state_size": self.state_size, "parameter_count": self.parameter_count,
            "step": {"flops": self.cost.flops, "libm_calls": self.cost.libm, "cycles_bound": self.cost.cycles()},
        }


def export_c(model: FrictionModel, source: str = "", axis: str = "linear") -> ExportResult:
    """Generate C99 (header and source, libm only) of a friction model's step.

    Parameters
    ----------
    model : FrictionModel
        Any registered friction model (static maps, direction-dependent ones included,
        Dahl, LuGre, Maxwell-slip, GMS, bristle): its ``kernel()`` form is exported.
    source : str, optional
        Where the model comes from (a file name), quoted in the header comment.
    axis : {"linear", "rotary"}
        Axis kind of the model (:mod:`ident.units`). On a rotary axis every unit in the comments
        of both files is the rotary one (velocity [rad/s], friction torque [N m], angle [rad], the
        parameters' units) and the header names the axis; the code and the numbers are the same.

    Returns
    -------
    ExportResult
        The two texts and the step's operation bound.

    Raises
    ------
    InputError
        When ``model`` has no kernel form, or its kernel kind is not driven by velocity alone.

    Examples
    --------
    >>> from ident.models import GMS
    >>> result = export_c(GMS())
    >>> result.state_size, "malloc" in result.source
    (9, False)
    >>> export_c(42)
    Traceback (most recent call last):
    ...
    ident.errors.InputError: The 'model' parameter must be a friction model with a kernel form. Got int instead.
    """
    kernel = getattr(model, "kernel", None)
    if not callable(kernel):
        raise InputError(
            f"The 'model' parameter must be a friction model with a kernel form. Got {type(model).__name__} instead.")
    kind_number, p, st0 = kernel()
    try:
        layout = friction_layout(kind_number)
    except ValueError:
        layout = None
    if layout is None or layout.name not in EXPORT_KINDS:
        name = layout.name if layout is not None else str(kind_number)
        raise InputError(f"The 'model' parameter must have a kernel of kind {', '.join(EXPORT_KINDS)} "
                         f"(driven by velocity alone). Got kind {name!r} instead.")
    n_p, n_s = friction_sizes(kind_number, p)
    n = element_count(kind_number, p)[1]
    name = str(getattr(model, "MODEL", layout.name))
    cost = position_step_cost(p) if layout.name == "position" else step_cost(layout.name, n)
    size = max(n_s, 1)
    parameters = model.parameters() if callable(getattr(model, "parameters", None)) else {}
    origin = f" (from {source})" if source else ""
    guard = "IDENT_FRICTION_H"
    u = unit_system(axis)
    force = "torque" if axis != "linear" else "force"
    axis_comment = [f" * {line}." for line in (axis_line(axis),) if line is not None]
    header = "\n".join([
        f"/* {HEADER_NAME}: friction model '{name}'{origin}, exported by friction-ident.",
        *axis_comment,
        " *",
        " * Dependency-free C99 (libm only), for a real-time target:",
        " *   ident_friction_state s;  ident_friction_init(&s);",
        " *   double F = ident_friction_step(&s, velocity, dt);",
        f" * returns the friction {force} [{u.force}] at the end of a step of dt [s] at constant velocity "
        f"[{u.velocity}]",
        " * (SI units; the same kernel and numbers as the model's simulation in friction-ident).",
        " * No allocation, no global state, no recursion: every loop runs over the model's",
        f" * {n} element(s) (0: none){_position_loop(p) if layout.name == 'position' else ''}.",
        " *",
        f" * Bound per step (worst path, counted on the kernel): {cost.flops} floating-point",
        f" * operations and comparisons, {cost.libm} libm calls (exp, pow, fmod or sin); about",
        f" * {cost.cycles()} cycles at most at 4 cycles an operation and 150 a libm call.",
        " * Compile without -ffast-math, with -ffp-contract=off for bit-identical numbers.",
        " *",
        " * Model parameters:",
        *_comment_lines(parameters, getattr(model, "PARAMETERS", ()), axis),
        " */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        f"#define IDENT_FRICTION_STATE_SIZE {size}",
        "",
        "typedef struct {",
        (f"    double state[IDENT_FRICTION_STATE_SIZE]; /* the {'angle' if axis != 'linear' else 'position'} "
         f"[{u.position}], then the inner model's state */"
         if layout.name == "position" else
         "    double state[IDENT_FRICTION_STATE_SIZE]; /* kernel state (element forces, strains...) */"),
        f"    double v_pos, v_neg;                    /* speeds where the Stribeck term is exactly 0 [{u.velocity}] */",
        f"    double decay_s, decay_dt, decay;        /* last relaxation factor and its (s [{u.force}], dt [s]) */",
        "} ident_friction_state;",
        "",
        "/* At rest, no pre-sliding memory. */",
        "void ident_friction_init(ident_friction_state *s);",
        "",
        *([f"/* Advance the state over dt [s] at constant velocity [{u.velocity}]; friction {force} [{u.force}] "
           "at the end,",
           f" * g(x) at the new {'angle' if axis != 'linear' else 'position'} included. */"]
          if layout.name == "position" else
          [f"/* Advance the state over dt [s] at constant velocity [{u.velocity}]; friction {force} [{u.force}] "
           "at the end. */"]),
        "double ident_friction_step(ident_friction_state *s, double velocity, double dt);",
        "",
        *(_position_declarations(axis) if layout.name == "position" else []),
        f"#endif /* {guard} */",
        "",
    ])
    st0_text = _array([float(v) for v in st0]) if n_s else "0.0"
    source_text = "\n".join([
        f"/* {SOURCE_NAME}: friction model '{name}'{origin}, exported by friction-ident.",
        *axis_comment,
        " * The kernel functions below are those of friction-ident's compiled simulation kernel,",
        (" * verbatim; the model is the constant parameter vector IDENT_P. */" if axis == "linear" else
         f" * verbatim (their unit comments in the {axis} axis' units); the model is the constant parameter"),
        *([] if axis == "linear" else [" * vector IDENT_P. */"]),
        "#include <math.h>",
        "",
        f'#include "{HEADER_NAME}"',
        "",
        c_header().rstrip(),
        "",
        _axis_units(kernel_section(), axis).rstrip(),
        "",
        "/* ---- the exported model ------------------------------------------------------ */",
        "",
        f"#define IDENT_FRICTION_KIND {layout.macro}",
        "",
        f"static const double IDENT_P[{n_p}] = {{",
        f"    {_array([float(v) for v in p])}",
        "};",
        "",
        "static const double IDENT_STATE0[IDENT_FRICTION_STATE_SIZE] = {",
        f"    {st0_text}",
        "};",
        "",
        "void ident_friction_init(ident_friction_state *s)",
        "{",
        "    const model_t m = model_of(IDENT_P);",
        "    for (int i = 0; i < IDENT_FRICTION_STATE_SIZE; i++) {",
        "        s->state[i] = IDENT_STATE0[i];",
        "    }",
        "    s->v_pos = m.v_pos;",
        "    s->v_neg = m.v_neg;",
        "    s->decay_s = m.decay_s;",
        "    s->decay_dt = m.decay_dt;",
        "    s->decay = m.decay;",
        "}",
        "",
        "double ident_friction_step(ident_friction_state *s, double velocity, double dt)",
        "{",
        "    model_t m = {IDENT_P, s->v_pos, s->v_neg, s->decay_s, s->decay_dt, s->decay};",
        "    const double force = friction_step(IDENT_FRICTION_KIND, &m, s->state, velocity, dt);",
        "    s->decay_s = m.decay_s;",
        "    s->decay_dt = m.decay_dt;",
        "    s->decay = m.decay;",
        "    return force;",
        "}",
        "",
        *(_POSITION_DEFINITIONS if layout.name == "position" else []),
    ])
    return ExportResult(model=name, kind=layout.name, header=header, source=source_text, state_size=size,
                        parameter_count=n_p, cost=cost, friction=model, axis=axis)


__all__ = ["EXPORT_KINDS", "HEADER_NAME", "SOURCE_NAME", "ExportResult", "StepCost", "element_count", "export_c",
           "kernel_section", "position_step_cost", "step_cost", "stribeck_speeds"]
