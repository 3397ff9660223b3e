"""HDF5 results: crash-safe writer and reader (layout in results/SCHEMA.md)."""

from sbtv.store.case import CaseResult
from sbtv.store.hdf5 import CaseRecord, Results, ResultsWriter, open_results

__all__ = ["CaseRecord", "CaseResult", "Results", "ResultsWriter", "open_results"]
