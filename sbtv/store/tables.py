"""Column tables in HDF5 groups: the one reader and writer of every results table.

A table is a mapping of column name to a 1-D sequence of numbers or strings (or a 2-D
array whose column names sit in the dataset's ``columns`` attribute). The study store
(:mod:`sbtv.store.hdf5`) and the solver-comparison store (:mod:`sbtv.store.comparison`)
both write through :func:`write_table`; readers use :func:`read_table`.
"""

from __future__ import annotations

import json
from collections.abc import Collection, Mapping
from typing import Any

import h5py
import numpy as np

from sbtv.errors import ConfigError

STRING_DTYPE = h5py.string_dtype()
"""Variable-length UTF-8 strings."""


def checksummed(grp: h5py.Group, key: str, data: Any, **kw: Any) -> h5py.Dataset:
    """``grp.create_dataset`` with HDF5's Fletcher-32 checksum on the data (a flipped byte
    then fails the read instead of turning an a_y of 4.39 into 70.2 m/s²); scalar and empty
    datasets and variable-length strings (statuses, criteria, messages), which HDF5 cannot
    filter, are written plainly."""
    arr = np.asarray(data) if "dtype" not in kw else data
    text = "dtype" in kw and h5py.check_string_dtype(kw["dtype"]) is not None
    if np.ndim(arr) >= 1 and np.size(arr) > 0 and not text:
        kw["fletcher32"] = True
    return grp.create_dataset(key, data=arr, **kw)


def write_table(grp: h5py.Group, tab: Mapping[str, Any]) -> None:
    """Write a column table into ``grp``: one dataset per column, strings as UTF-8 variable
    length strings, everything else as a numpy array; each with a checksum
    (:func:`checksummed`)."""
    for key, val in tab.items():
        if isinstance(val, list | tuple) and (not val or isinstance(val[0], str)):
            checksummed(grp, key, np.array(list(val), dtype=object), dtype=STRING_DTYPE)
        else:
            checksummed(grp, key, np.asarray(val))


def read_dataset(ds: h5py.Dataset) -> Any:
    """``ds[()]``, or a ConfigError naming the file and the dataset when its data cannot be
    read (a checksum mismatch: the file was damaged after it was written)."""
    try:
        return ds[()]
    except (OSError, RuntimeError) as exc:
        raise ConfigError(str(ds.file.filename), str(ds.name), "an intact dataset (reading "
                          f"it failed: {exc}; the file was damaged after sbtv wrote it)"
                          ) from None


def read_table(g: h5py.Group, only: Collection[str] | None = None
               ) -> tuple[dict[str, np.ndarray], dict[str, list[str]]]:
    """Read a column table written by :func:`write_table`: the columns (strings decoded)
    and, for 2-D columns with a ``columns`` attribute, their column names; ``only``: just
    these columns (those the table has), each a dataset read on its own."""
    tab, cols = {}, {}
    items = g.items() if only is None else ((k, g[k]) for k in only if k in g)
    for k, ds in items:
        v = read_dataset(ds)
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


