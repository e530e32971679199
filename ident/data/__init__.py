"""Records of an axis: the :class:`Dataset`, loaders for CSV / MAT / tribometer files, CSV writer."""

from ident.data.dataset import Dataset, derivatives
from ident.data.loaders import (
    CONTRACT_COLUMNS,
    MIN_SAMPLES,
    UNITS,
    load_emps,
    load_record,
    load_tribometer,
    unit_factor,
    write_csv,
)
from ident.data.preprocess import Preprocessed, Preprocessing

__all__ = [
    "CONTRACT_COLUMNS",
    "MIN_SAMPLES",
    "UNITS",
    "Dataset",
    "Preprocessed",
    "Preprocessing",
    "derivatives",
    "load_emps",
    "load_record",
    "load_tribometer",
    "unit_factor",
    "write_csv",
]
