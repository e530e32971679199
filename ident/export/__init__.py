"""Export of fitted friction models for real-time targets.

* :func:`export_c`: a friction model as dependency-free C99 (a ``.h`` and a ``.c``, libm
  only), built from the friction step kernels of the compiled backend
  (``ident/kernels/ckernel.c``) with the model's parameters as constant data.
"""

from ident.export.c99 import EXPORT_KINDS, HEADER_NAME, SOURCE_NAME, ExportResult, export_c, kernel_section

__all__ = ["EXPORT_KINDS", "HEADER_NAME", "SOURCE_NAME", "ExportResult", "export_c", "kernel_section"]
