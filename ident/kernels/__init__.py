"""Simulation kernels: the leaf of the package, imported by models and simulation alike.

* :mod:`ident.kernels.layout`: kernel kind numbers and vector sizes (the one table),
* :mod:`ident.kernels.friction`: plain-Python step kernels of the friction models,
* :mod:`ident.kernels.native`: the compiled backend (``ckernel.c``), built at first use.

Nothing here imports another part of ``ident``.
"""
