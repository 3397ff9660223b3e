"""Growing CSC sparsity patterns for back-ends that keep a factorisation between QPs."""

from __future__ import annotations

from typing import Any

import numpy as np


class Pattern:
    """A CSC sparsity pattern that only grows: the nonzeros seen so far (plus ``always``)
    within ``region`` (entries outside it are ignored: the lower triangle for OSQP's
    upper-triangular P, so the symmetric B is read without a ``numpy.triu`` copy), with
    the gather index that fills its data array from a dense matrix."""

    def __init__(self, dense: np.ndarray, always: np.ndarray,
                 region: np.ndarray | None = None) -> None:
        self.shape = dense.shape
        self.region = np.ones(self.shape, bool) if region is None else region
        self.mask = ((dense != 0) | always) & self.region
        self._index()

    def _index(self) -> None:
        idx = np.flatnonzero(self.mask.ravel(order="F"))  # CSC order of the entries
        self.rows, self.cols = idx % self.shape[0], idx // self.shape[0]
        self.take = self.rows * self.shape[1] + self.cols  # their C-order positions
        self.outside = np.flatnonzero((self.region & ~self.mask).ravel())

    def covers(self, dense: np.ndarray) -> bool:
        """Whether every nonzero of ``dense`` in the region lies in the pattern."""
        return not dense.reshape(-1)[self.outside].any()

    def grow(self, dense: np.ndarray) -> None:
        """Add the nonzeros of ``dense`` in the region."""
        self.mask |= (dense != 0) & self.region
        self._index()

    def csc(self, dense: np.ndarray) -> Any:
        """The scipy CSC matrix on this pattern (explicit zeros kept)."""
        import scipy.sparse as sp

        indptr = np.searchsorted(self.cols, np.arange(self.shape[1] + 1))
        return sp.csc_matrix((self.data(dense), self.rows, indptr), shape=self.shape)

    def data(self, dense: np.ndarray) -> np.ndarray:
        """The data array of ``dense`` on this pattern."""
        return dense.reshape(-1)[self.take]
