"""Exceptions of the workbench.

User mistakes (bad files, bad columns, bad values, bad model or controller parameters)
raise :class:`InputError`, a ``ValueError`` (:class:`ParameterError`, one of them, for a
parameter out of its table's bounds); the command line turns it into one line on stderr and exit code 2.
Computations that fail on valid input raise :class:`FitError`, a ``RuntimeError``
(exit code 1). A simulation that diverged warns with :class:`SimulationWarning`, saying
when its state left every plausible bound.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad input: a file, column or value that is not what was expected."""


class ParameterError(InputError):
    """A model's or controller's parameter out of its table's bounds or of the wrong type.

    The message names the parameter, not where its value came from: a caller that read the
    value from a file prefixes the file.
    """


class FitError(RuntimeError):
    """A computation (fit, simulation) failed on valid input; the message says why."""


class SimulationWarning(RuntimeWarning):
    """A simulation that ran but whose result is not usable as it stands (a closed loop that diverged)."""
