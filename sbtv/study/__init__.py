"""Studies: TOML files declaring cases, grids and sensitivity analyses; running them."""

from sbtv.study.schema import Case, Study, load_study, parse_study

__all__ = ["Case", "Study", "load_study", "parse_study"]
