"""The CLI runs BLAS on one thread unless the user set a thread count (``ident.cli.one_blas_thread``)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PROBE = ("import os, sys; from ident.cli import one_blas_thread; one_blas_thread(); "
         "print(os.environ.get('OPENBLAS_NUM_THREADS'), 'numpy' in sys.modules)")


def _probe(**env: str) -> str:
    clean = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS",
                                                               "OMP_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", PROBE], env={**clean, "PYTHONPATH": str(ROOT), **env},
                         capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_one_blas_thread_by_default_and_the_users_choice_kept() -> None:
    assert _probe() == "1 False"  # set before numpy loads
    assert _probe(OPENBLAS_NUM_THREADS="2") == "2 False"
    assert _probe(OMP_NUM_THREADS="2") == "None False"  # OpenBLAS reads OMP_NUM_THREADS: left to it
