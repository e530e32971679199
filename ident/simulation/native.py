"""Former home of the compiled backend, now :mod:`ident.kernels.native`.

Kept so existing imports keep working; new code imports :mod:`ident.kernels.native`.
"""

from ident.kernels.native import (  # noqa: F401
    ABI,
    FLAGS,
    CompiledBackendWarning,
    KernelLibrary,
    build,
    cache_dir,
    compiler,
    kernel_sizes,
    library_path,
    load,
    source_text,
)
