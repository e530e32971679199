"""Library parameter names -> command-line flags, for the messages the commands print.

The library names its API parameters in its errors (``The 'cutoff_hz' parameter must be
...``); a command prints the same message with its own flags (``--cutoff must be ...``).
One mapping per command, applied by :func:`ident.cli.main` to every
:class:`~ident.errors.InputError` and :class:`~ident.errors.FitError`.
"""

from __future__ import annotations

import re

_DATA = {"force_gain": "--force-gain", "columns": "--column", "axis": "--rotary"}

COMMAND_FLAGS: dict[str, dict[str, str]] = {
    "generate": {"seed": "--seed", "out": "--out"},
    "plan": {
        "stroke": "--stroke", "max_velocity": "--max-velocity", "max_acceleration": "--max-acceleration",
        "max_jerk": "--max-jerk", "sample_time": "--sample-time", "force_limit": "--force-limit", "mass": "--mass",
        "friction_force": "--friction-force", "stribeck_velocity": "--stribeck-velocity", "speeds": "--speeds",
        "hold_time": "--hold-time", "min_hold_time": "--min-hold-time", "pitch": "--pitch", "pitches": "--pitches",
        "max_displacement": "--max-displacement", "frequency": "--frequency", "gross_amplitude": "--gross-amplitude",
        "gross_frequency": "--gross-frequency", "gross_cycles": "--gross-cycles", "velocity": "--velocity",
        "f_min": "--f-min", "f_max": "--f-max", "n_lines": "--lines", "period": "--period", "periods": "--periods",
        "seed": "--seed",
    },
    "fit-static": {
        **_DATA, "mass": "--mass", "estimate_mass": "--estimate-mass", "offset": "--offset",
        "asymmetric": "--asymmetric", "cutoff_hz": "--cutoff", "decimation": "--decimate", "model": "--model",
        "route": "--route", "position_force": "--position-force",
    },
    "fit-plant": {
        **_DATA, "static": "--static", "nperseg": "--nperseg", "min_coherence": "--min-coherence",
        "fit_delay": "--no-delay",
    },
    "fit-gms": {
        **_DATA, "elements": "--elements", "mass": "--mass", "cutoff_hz": "--cutoff", "static": "--static",
        "fit_sum_W": "--free-sum-w",
    },
    "validate": {
        **_DATA, "sample_time": "--sample-time", "duration": "--duration", "revolutions": "--duration",
        "periods": "--duration", "encoder_resolution": "--encoder", "position_noise": "--noise",
        "observer_bandwidth_hz": "--observer", "force_limit": "--force-limit", "radius": "--radius",
        "frequency": "--frequency", "substeps": "--substeps", "plant_params": "--plant-params",
        "plant_model": "--plant-model", "reference": "--reference", "compare": "--compare",
        "baseline": "--baseline", "controller": "--controller", "feedforward": "--feedforward",
        "seed": "--seed", "start": "--sweep START", "stop": "--sweep STOP", "n": "--sweep N",
        "values": "--sweep", "parameter": "--sweep", "bandwidth": "--bandwidth", "lam": "--lam", "K": "--K",
        "delta": "--delta", "phi": "--phi", "rc_gain": "--rc-gain", "rc_lead": "--rc-lead",
        "loop": "--loop", "monte_carlo": "--monte-carlo", "y": "the -x/-y options", "scale_y": "--scale-y",
        "kp": "--kp", "kv": "--kv", "model": "--model",
    },
    "demo": {"seed": "--seed", "out_dir": "--out", "plot": "--plot"},
    "predict": {**_DATA},
    "replay": {**_DATA, "substeps": "--substeps"},
}
COMMAND_FLAGS["tune"] = {
    "model": "--model", "controller": "--controller", "max_chattering": "--max-chattering",
    "force_limit": "--force-limit",
    "robust": "--robust", "plant_params": "--plant-params", "plant_model": "--plant-model", "radius": "--radius",
    "frequency": "--frequency", "duration": "--duration", "revolutions": "--duration", "sample_time": "--sample-time",
    "seed": "--seed",
}

_OR_NONE = re.compile(r",? or None\b")

# A quoted name, not a value (after "Got") and not a model file's parameter ("parameter 'x'",
# "The 'x' parameter of model ..."), with the words around it that the flag replaces.
_NAME = re.compile(r"(?P<the>\b[Tt]he )?(?<!Got )(?<!parameter )'(?P<name>\w+)'"
                   r"(?! parameter of )(?P<kind> (?:parameter|file|path)\b)?")


def to_flags(command: str, message: str) -> str:
    """``message`` with the library parameter names it quotes replaced by ``command``'s flags.

    A quoted name that is not one of the command's parameters (a column header, a model
    name), a quoted value after ``Got`` and a model file's parameter stay as they are.

    Examples
    --------
    >>> to_flags("fit-static", "The 'cutoff_hz' parameter must be positive. Got -1.0 instead.")
    '--cutoff must be positive. Got -1.0 instead.'
    >>> to_flags("fit-static", "give the 'mass' parameter (kg) or set 'estimate_mass'")
    'give --mass (kg) or set --estimate-mass'
    >>> to_flags("validate", "The 'sample_time' parameter must be at most 0.00625 s. Got inf instead.")
    '--sample-time must be at most 0.00625 s. Got inf instead.'
    >>> to_flags("fit-static", "The 'offset' parameter cannot be estimated with 'asymmetric': ...")
    '--offset cannot be estimated with --asymmetric: ...'
    >>> to_flags("fit-gms", "The 'elements' parameter must be an int in [1, 20] or 'auto'. Got 'mass' instead.")
    "--elements must be an int in [1, 20] or 'auto'. Got 'mass' instead."
    >>> to_flags("validate", "m.json: The 'delta' parameter of model 'stribeck' is missing.")
    "m.json: The 'delta' parameter of model 'stribeck' is missing."
    >>> to_flags("fit-gms", "The 'cutoff_hz' parameter must be a positive frequency in Hz or None. Got 0 instead.")
    '--cutoff must be a positive frequency in Hz. Got 0 instead.'
    """
    flags = COMMAND_FLAGS.get(command, {})
    said: list[bool] = []

    def flag(match: re.Match[str]) -> str:
        name = flags.get(match.group("name"))
        said.append(name is not None)
        return match.group(0) if name is None else name

    text = _NAME.sub(flag, message)
    # A flag is given or left out, never None: the library's "or None" has no meaning on the command line.
    return _OR_NONE.sub("", text) if any(said) else text
