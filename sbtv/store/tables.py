"""Column tables in HDF5 groups: the one reader and writer of every results table.

A table is a mapping of column name to a 1-D sequence of numbers or strings (or a 2-D
array whose column names sit in the dataset's ``columns`` attribute). The study store
(:mod:`sbtv.store.hdf5`) and the solver-comparison store (:mod:`sbtv.store.comparison`)
both write through :func:`write_table`; readers use :func:`read_table`.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import h5py
import numpy as np

STRING_DTYPE = h5py.string_dtype()
"""Variable-length UTF-8 strings."""


def write_table(grp: h5py.Group, tab: Mapping[str, Any]) -> None:
    """Write a column table into ``grp``: one dataset per column, strings as UTF-8 variable
    length strings, everything else as a numpy array."""
    for key, val in tab.items():
        if isinstance(val, list | tuple) and (not val or isinstance(val[0], str)):
            grp.create_dataset(key, data=np.array(list(val), dtype=object), dtype=STRING_DTYPE)
        else:
            grp.create_dataset(key, data=np.asarray(val))


def read_table(g: h5py.Group) -> tuple[dict[str, np.ndarray], dict[str, list[str]]]:
    """Read a column table written by :func:`write_table`: the columns (strings decoded)
    and, for 2-D columns with a ``columns`` attribute, their column names."""
    tab, cols = {}, {}
    for k, ds in g.items():
        v = ds[()]
        if ds.dtype.kind == "O" or h5py.check_string_dtype(ds.dtype):
            v = np.array([x.decode() if isinstance(x, bytes) else x for x in v], dtype=object)
        tab[k] = v
        if "columns" in ds.attrs:
            cols[k] = json.loads(ds.attrs["columns"])
    return tab, cols


def to_python(v: Any) -> Any:
    """A stored scalar as a plain Python value (bytes decoded, numpy scalars unwrapped)."""
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v


