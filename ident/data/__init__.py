"""Records of an axis: the :class:`Dataset`, loaders for CSV / MAT / tribometer files, CSV writer, preprocessing."""

from ident.data.dataset import Columns, Dataset, derivatives, describe_time
from ident.data.loaders import (
    CONTRACT_COLUMNS,
    MIN_SAMPLES,
    UNITS,
    DataWarning,
    load_columns,
    load_emps,
    load_frame,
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
    "Columns",
    "DataWarning",
    "Dataset",
    "Preprocessed",
    "Preprocessing",
    "derivatives",
    "describe_time",
    "load_columns",
    "load_emps",
    "load_frame",
    "load_record",
    "load_tribometer",
    "unit_factor",
    "write_csv",
]
