"""Former home of the friction step kernels, now :mod:`ident.kernels.friction`.

Kept so existing imports keep working; new code imports :mod:`ident.kernels.friction`.
"""

from ident.kernels.friction import *
