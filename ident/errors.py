"""Exceptions of the workbench.

User mistakes (bad files, bad columns, bad values) raise :class:`InputError`, a
``ValueError``; the command line turns it into one line on stderr and exit code 2.
Computations that fail on valid input raise :class:`FitError`, a ``RuntimeError``
(exit code 1).
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad input: a file, column or value that is not what was expected."""


class FitError(RuntimeError):
    """A computation (fit, simulation) failed on valid input; the message says why."""
