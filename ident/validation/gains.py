"""Controllers and gains a validation run accepts (a leaf module: no numpy, for fast command help).

Examples
--------
>>> sorted(g for g, (_, _, used_by) in GAINS.items() if "smc-sat" in used_by)
['K', 'lam', 'phi']
"""

from __future__ import annotations

CONTROLLERS = ("pid", "smc", "smc-pseudo", "smc-sat")

# Gains a user may set (flags and --sweep): name -> (unit, meaning, controllers it applies to).
GAINS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "bandwidth": ("Hz", "PID closed-loop bandwidth (triple-pole placement on the design mass)", ("pid",)),
    "lam": ("1/s", "SMC sliding-surface slope lambda, s = lambda e + de/dt", ("smc", "smc-pseudo", "smc-sat")),
    "K": ("N", "SMC switching gain", ("smc", "smc-pseudo", "smc-sat")),
    "delta": ("m/s", "pseudo-sliding constant, sw = s / (|s| + delta)", ("smc-pseudo",)),
    "phi": ("m/s", "boundary-layer width, sw = sat(s / phi)", ("smc-sat",)),
}
DEFAULT_GAINS = {"bandwidth": 30.0, "lam": 300.0, "K": 40.0, "delta": 2e-4, "phi": 2e-4}
