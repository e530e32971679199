"""The closed-loop engine (compiled kernel with a plain-Python reference) and its batch path."""

from ident.simulation.batch import ClosedLoopRun, simulate_batch
from ident.simulation.engine import ClosedLoopResponse, simulate_closed_loop, step_limit

__all__ = ["ClosedLoopRun", "simulate_batch", "ClosedLoopResponse", "simulate_closed_loop", "step_limit"]
