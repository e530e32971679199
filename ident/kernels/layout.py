"""Kernel layout: the one table of kernel kind numbers and vector sizes.

Both backends read it: the Python step kernels (:mod:`ident.kernels.friction`) and the
compiled kernel, whose C source gets the numbers from :func:`c_header`, a block of
``#define`` lines prepended to ``ckernel.c`` at build time (:mod:`ident.kernels.native`).

A friction kernel's parameter list ``p`` starts with the 10-value static block (F_c,
F_s, v_s, delta, sigma_2 of the positive then of the negative direction); models with
elements carry their element count ``N`` at ``count_index``. Sizes are

    len(p)  = p_fixed + p_per_element * N
    len(st) = s_fixed + s_per_element * N

The composite kind ``position`` (a friction model plus a position-dependent force
``g(x)``, :mod:`ident.models.position`) wraps another kernel: its parameter list is the
inner model's static block, a 5-value header (inner kind, ``len(inner p)``,
``len(inner st)``, force form, its count ``M``), the inner parameter list, then the
force's ``POSITION_FORCE_WIDTH[form] * M`` values; its state is the position followed by
the inner state (:func:`position_sizes`).

Examples
--------
>>> FRICTION["gms"].kind, friction_sizes(FRICTION["gms"].kind, [0.0] * 11 + [4.0] + [0.0] * 8)
(4, (20, 9))
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class KernelLayout:
    """Kind number and vector sizes of one kernel.

    Attributes
    ----------
    name : str
        Kernel name (the C macro is ``IDENT_KIND_`` + the upper-case name, ``-`` as ``_``).
    kind : int
        Kind number shared by both backends.
    p_fixed, p_per_element : int
        Parameter-list length without elements and per element.
    s_fixed, s_per_element : int
        State-list length without elements and per element.
    count_index : int or None
        Index of the element count ``N`` in the parameter list (None: no elements).
    """

    name: str
    kind: int
    p_fixed: int
    p_per_element: int = 0
    s_fixed: int = 0
    s_per_element: int = 0
    count_index: int | None = None

    @property
    def macro(self) -> str:
        """Name of the C macro holding the kind number."""
        return "IDENT_KIND_" + self.name.upper().replace("-", "_")


STATIC_BLOCK = 10
"""Length of the static block at the start of every friction parameter list."""

FRICTION: dict[str, KernelLayout] = {
    layout.name: layout
    for layout in (
        KernelLayout("static", 0, STATIC_BLOCK),
        KernelLayout("dahl", 1, STATIC_BLOCK + 2, s_fixed=1),
        KernelLayout("lugre", 2, STATIC_BLOCK + 2, s_fixed=1),
        KernelLayout("maxwell-slip", 3, STATIC_BLOCK + 1, 2, 0, 1, count_index=STATIC_BLOCK),
        KernelLayout("gms", 4, STATIC_BLOCK + 2, 2, 1, 2, count_index=STATIC_BLOCK + 1),
        KernelLayout("bristle", 5, STATIC_BLOCK + 3, 0, 0, 1, count_index=STATIC_BLOCK),
        KernelLayout("position", 6, STATIC_BLOCK + 5, s_fixed=1),
    )
}
"""Friction kernels by name (p and st layouts: :mod:`ident.kernels.friction`)."""

CONTROLLER: dict[str, KernelLayout] = {
    layout.name: layout
    for layout in (
        KernelLayout("pid", 0, 8, s_fixed=4), KernelLayout("smc", 1, 8, s_fixed=3),
        KernelLayout("cascade", 2, 7, s_fixed=4), KernelLayout("emps", 3, 3, s_fixed=3),
    )
}
"""Controller kernels by name (layouts: ``ident.control.pid``, ``smc``, ``cascade`` and ``emps``)."""

POSITION_HEADER = STATIC_BLOCK + 5
"""Start of the inner parameter list in a ``position`` kernel's parameter list."""

POSITION_FORCE_WIDTH = {0: 3, 1: 5}
"""Values per entry of a position force in the kernel: form 0, periodic (wavenumber
``2 pi n_j / pitch`` [rad/m], amplitude [N], phase [rad] per harmonic); form 1,
tabulated cubic spline (knot [m], then the four coefficients of the cubic that starts
there, constant term first, per knot)."""

_FRICTION_BY_KIND = {layout.kind: layout for layout in FRICTION.values()}
_CONTROLLER_BY_KIND = {layout.kind: layout for layout in CONTROLLER.values()}


def friction_layout(kind: int) -> KernelLayout:
    """Layout of the friction kernel ``kind``; ValueError for an unknown kind."""
    try:
        return _FRICTION_BY_KIND[kind]
    except (KeyError, TypeError):
        raise ValueError(f"unknown friction kernel kind {kind!r}") from None


def friction_sizes(kind: int, p: Sequence[float]) -> tuple[int, int]:
    """``(len(p), len(st))`` of a friction kernel with parameters ``p``; ValueError if malformed."""
    layout = friction_layout(kind)
    if layout.name == "position":
        return position_sizes(p)
    n = 0
    if layout.count_index is not None:
        index = layout.count_index
        if len(p) <= index or not float(p[index]).is_integer() or p[index] < 0:
            raise ValueError(f"friction parameters: element count expected at index {index}")
        n = int(p[index])
    return layout.p_fixed + layout.p_per_element * n, layout.s_fixed + layout.s_per_element * n


def position_sizes(p: Sequence[float]) -> tuple[int, int]:
    """``(len(p), len(st))`` of a ``position`` kernel; ValueError if malformed.

    The inner kernel must be another kind (no nesting) with the sizes the header says.

    Examples
    --------
    >>> p = [0.0] * 10 + [0.0, 10.0, 0.0, 0.0, 2.0] + [0.0] * 10 + [0.0] * 6
    >>> position_sizes(p)
    (31, 1)
    """
    if len(p) < POSITION_HEADER or not all(float(value).is_integer() and value >= 0
                                           for value in p[STATIC_BLOCK:POSITION_HEADER]):
        raise ValueError("position kernel parameters: the header expects 5 non-negative integers at index 10")
    inner, n_p, n_s, form, count = (int(value) for value in p[STATIC_BLOCK:POSITION_HEADER])
    if inner == FRICTION["position"].kind or inner not in _FRICTION_BY_KIND:
        raise ValueError(f"position kernel parameters: inner kind {inner} is not a plain friction kernel")
    if form not in POSITION_FORCE_WIDTH or count < 1:
        raise ValueError(f"position kernel parameters: force form {form} with {count} entries is not known")
    inner_p = p[POSITION_HEADER:POSITION_HEADER + n_p]
    if len(inner_p) != n_p or friction_sizes(inner, inner_p) != (n_p, n_s):
        raise ValueError("position kernel parameters: the inner kernel's sizes do not match the header")
    return POSITION_HEADER + n_p + POSITION_FORCE_WIDTH[form] * count, 1 + n_s


def state_size(kind: int, p: Sequence[float]) -> int:
    """Length of the state list of friction kernel ``kind`` with parameters ``p``.

    Examples
    --------
    >>> state_size(FRICTION["maxwell-slip"].kind, [0.0] * 10 + [3.0] + [0.0] * 6)
    3
    """
    return friction_sizes(kind, p)[1]


def controller_sizes(kind: int) -> tuple[int, int]:
    """``(len(cp), len(cs))`` of controller kernel ``kind``; ValueError for an unknown kind."""
    try:
        layout = _CONTROLLER_BY_KIND[kind]
    except (KeyError, TypeError):
        raise ValueError(f"unknown controller kernel kind {kind!r}") from None
    return layout.p_fixed, layout.s_fixed


def c_header() -> str:
    """The ``#define`` lines of the kind numbers, prepended to the C source at build time.

    Examples
    --------
    >>> c_header().splitlines()[1]
    '#define IDENT_KIND_STATIC 0'
    """
    lines = ["/* Generated from ident/kernels/layout.py: kernel kind numbers. */"]
    lines += [f"#define {layout.macro} {layout.kind}" for layout in FRICTION.values()]
    lines.append(f"#define IDENT_KIND_FRICTION_MAX {max(_FRICTION_BY_KIND)}")
    lines.append(f"#define IDENT_POSITION_HEADER {POSITION_HEADER}")
    lines += [f"#define IDENT_KIND_{layout.name.upper()} {layout.kind}" for layout in CONTROLLER.values()]
    return "\n".join(lines) + "\n"
