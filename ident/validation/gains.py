"""Controllers and gains a validation run accepts, read from the controller registry
(:mod:`ident.control.registry`, a pure table: no numpy, for fast command help).

Examples
--------
>>> sorted(g for g, (_, _, used_by) in GAINS.items() if "smc-sat" in used_by)
['K', 'lam', 'phi']
>>> GAINS["bandwidth"][2]
('pid', 'cascade')
>>> GAINS["rc_gain"][2]
('+rc',)
>>> gain_unit("K", "rotary"), gain_unit("rc_lead", "rotary"), unit_help("N")
('N m', 'samples', 'N; N m on a rotary axis')
"""

from __future__ import annotations

from ident.control.registry import ADD_ONS as _ADD_ONS
from ident.control.registry import CONTROLLERS as _REGISTRY
from ident.control.registry import GAINS as _GAINS

CONTROLLERS = tuple(_REGISTRY)

# Gains a user may set (flags and --sweep): name -> (unit, meaning, controllers it applies to);
# an add-on's gains apply to the runs labelled CTRL+NAME, written "+NAME".
GAINS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    name: (unit, meaning, tuple(c for c, e in _REGISTRY.items() if name in e.gains)
           + tuple(f"+{a}" for a, e in _ADD_ONS.items() if name in e.gains))
    for name, (unit, meaning, _) in _GAINS.items()
}
DEFAULT_GAINS = {name: default for name, (_, _, default) in _GAINS.items()}


def gain_unit(name: str, axis: str = "linear") -> str:
    """Unit of the gain ``name`` on an axis kind (``K``: N, or N m on a rotary axis: :func:`ident.units.render_unit`);
    a unit without a length or force dimension (``Hz``, ``samples``) is the same on both."""
    from ident.units import render_unit

    return render_unit(GAINS[name][0], axis)


def unit_help(unit: str) -> str:
    """A linear SI unit for an option's help, with its rotary unit when that differs (``N; N m on a rotary axis``)."""
    from ident.units import render_unit

    rotary = render_unit(unit, "rotary")
    return unit if rotary == unit else f"{unit}; {rotary} on a rotary axis"
