"""The laws an estimated vehicle value may carry (a vehicle file's ``uncertainty = {...}``
next to the value, or a study's ``[[uncertainty]] parameters``): ``uniform`` on [low, high];
``normal`` with mean (default: the value) and sd, truncated to [low, high] (required: every
parameter has a physical range); ``triangular`` on [low, high] with its mode (default: the
value). The analyses are :mod:`sbtv.study.uncertainty`'s."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

DISTRIBUTIONS = ("uniform", "normal", "triangular")
"""The laws an uncertainty may take."""

@dataclass(frozen=True)
class Distribution:
    """One parameter's law (SI units): see the module docstring."""

    dist: str
    low: float
    high: float
    mean: float | None = None
    sd: float | None = None
    mode: float | None = None

    def _frozen(self) -> Any:
        from scipy import stats

        if self.dist == "uniform":
            return stats.uniform(self.low, self.high - self.low)
        if self.dist == "normal":
            assert self.mean is not None and self.sd is not None
            a, b = (self.low - self.mean) / self.sd, (self.high - self.mean) / self.sd
            return stats.truncnorm(a, b, loc=self.mean, scale=self.sd)
        width = self.high - self.low
        assert self.mode is not None
        return stats.triang((self.mode - self.low) / width, loc=self.low, scale=width)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """The values at probabilities ``u`` (inverse distribution function)."""
        return np.asarray(self._frozen().ppf(u), float)

    def expectation(self) -> float:
        """E theta."""
        return float(self._frozen().mean())

    def variance(self) -> float:
        """Var theta."""
        return float(self._frozen().var())

    def poincare(self) -> float:
        """An upper bound of the law's Poincare constant (module docstring)."""
        pw = (self.high - self.low) ** 2 / math.pi**2
        if self.dist == "normal":
            assert self.sd is not None
            return min(self.sd**2, pw)
        return pw

    def as_dict(self) -> dict[str, Any]:
        """The law as a table (for the results file)."""
        return {k: v for k, v in (("dist", self.dist), ("low", self.low), ("high", self.high),
                                  ("mean", self.mean), ("sd", self.sd), ("mode", self.mode))
                if v is not None}


def distribution(table: Mapping[str, Any], value: float, lo: float, hi: float,
                 where: str) -> Distribution:
    """A :class:`Distribution` from a table ``{dist, low, high[, mean, sd, mode]}`` (SI) for a
    parameter of nominal ``value`` and physical range [lo, hi]; raises ValueError naming the
    key (``where`` is prefixed) with what was expected."""
    if not isinstance(table, Mapping):
        raise ValueError(f"{where}: a table {{dist, low, high, ...}}")
    allowed = {"dist", "low", "high", "mean", "sd", "mode"}
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ValueError(f"{where}.{unknown[0]}: one of {sorted(allowed)}")
    dist = table.get("dist")
    if dist not in DISTRIBUTIONS:
        raise ValueError(f"{where}.dist: one of {list(DISTRIBUTIONS)} (got {dist!r})")
    for k in ("low", "high", "mean", "sd", "mode"):
        v = table.get(k)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int | float)
                              or not math.isfinite(v)):
            raise ValueError(f"{where}.{k}: a finite number (got {v!r})")
    if "low" not in table or "high" not in table:
        raise ValueError(f"{where}: low and high (every law is bounded: the parameter has a "
                         "physical range)")
    low, high = float(table["low"]), float(table["high"])
    if not low < high:
        raise ValueError(f"{where}.high: a value above low = {low:g} (got {high:g})")
    if low < lo or high > hi:
        raise ValueError(f"{where}: low and high inside the parameter's range [{lo:g}, "
                         f"{hi:g}] (got [{low:g}, {high:g}])")
    if not low <= value <= high:
        raise ValueError(f"{where}: low <= the value {value:g} <= high (got [{low:g}, "
                         f"{high:g}])")
    extra = {"uniform": (), "normal": ("mean", "sd"), "triangular": ("mode",)}[dist]
    for k in ("mean", "sd", "mode"):
        if k in table and k not in extra:
            raise ValueError(f"{where}.{k}: not a key of a {dist} law (its keys: dist, low, "
                             f"high{''.join(', ' + e for e in extra)})")
    if dist == "normal":
        if "sd" not in table:
            raise ValueError(f"{where}.sd: a standard deviation (the key is missing)")
        sd = float(table["sd"])
        mean = float(table.get("mean", value))
        if not sd > 0:
            raise ValueError(f"{where}.sd: a positive number (got {sd:g})")
        if not low <= mean <= high:
            raise ValueError(f"{where}.mean: a value in [low, high] (got {mean:g})")
        return Distribution("normal", low, high, mean=mean, sd=sd)
    if dist == "triangular":
        mode = float(table.get("mode", value))
        if not low <= mode <= high:
            raise ValueError(f"{where}.mode: a value in [low, high] (got {mode:g})")
        return Distribution("triangular", low, high, mode=mode)
    return Distribution("uniform", low, high)
