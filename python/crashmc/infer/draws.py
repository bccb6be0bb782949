"""The draws a Posterior's statistics come from, one interface for both engines (:class:`Draws`):

* :class:`IslandDraws` (the tempered engine): weighted records in independent islands, whose
  spread gives the Monte Carlo errors;
* :class:`WeightedDraws` (the weighted engine): exact statistics of every proposal
  (:class:`WeightedStats`) for the quantities it follows, its kept proposals for the others,
  and delta-method errors.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Optional, Protocol

import numpy as np

from crashmc.errors import InputError


def weighted_quantile(x: np.ndarray, w: np.ndarray, q) -> np.ndarray:
    """Quantiles of a weighted sample: the midpoint rule on the sorted values."""
    keep = np.isfinite(x) & (w > 0)
    x, w = x[keep], w[keep]
    if x.size == 0:
        return np.full(np.shape(q), np.nan)
    order = np.argsort(x, kind="stable")
    x, w = x[order], w[order]
    c = np.cumsum(w)
    c = (c - 0.5 * w) / c[-1]
    return np.interp(q, c, x)


def _scalar_or_array(out, q):
    return float(out[0]) if np.ndim(q) == 0 else out


class WeightedStats:
    """The weighted engine's statistics of every proposal: its accumulator
    (``_core.WeightedAccumulator``), the names of the columns it follows (name -> column) and
    the log likelihood its weights are relative to."""

    def __init__(self, acc, columns: dict, ll_ref: float):
        self.acc, self.columns, self.ll_ref = acc, dict(columns), float(ll_ref)

    @property
    def log_evidence(self) -> float:
        """log of the mean likelihood over all proposals (rejected ones count as zero)."""
        m = self.acc.weight_sum / self.acc.n
        return self.ll_ref + math.log(m) if m > 0 else -math.inf

    @property
    def log_evidence_se(self) -> float:
        """Delta method: sd(w) / (sqrt(n) mean(w))."""
        n, m = self.acc.n, self.acc.weight_sum / self.acc.n
        var = max(0.0, self.acc.weight_sum_sq / n - m * m)
        return math.sqrt(var / n) / m if m > 0 else math.nan


class Draws(Protocol):
    """What a Posterior's statistics and diagnostics read (q: a probability or an array of them)."""

    engine: str
    names: tuple
    values: np.ndarray
    weights: np.ndarray
    islands: int
    ess: float
    max_weight: float
    log_evidence: float
    log_evidence_se: float
    weighted: Optional[WeightedStats]

    def column(self, name: str) -> np.ndarray: ...
    def mean(self, name: str) -> float: ...
    def std(self, name: str) -> float: ...
    def quantile(self, name: str, q) -> Any: ...
    def cdf(self, name: str, value: float) -> float: ...
    def mean_se(self, name: str) -> float: ...
    def quantile_se(self, name: str, q) -> Any: ...
    def samples(self, k: int, *, resample: bool, seed: int) -> dict: ...
    def warnings(self) -> list: ...
    def degenerate(self) -> bool: ...
    def describe(self, particles: int, prior_ess: float, info: Mapping) -> tuple[str, str, str]: ...


class _KeptDraws:
    """Weighted records ``values`` (a column per name of ``names``) with ``weights``: the
    statistics of the records themselves."""

    weighted: Optional[WeightedStats] = None

    def __init__(self, names, values: np.ndarray, weights: np.ndarray):
        self.names = tuple(names)
        self._col = {n: k for k, n in enumerate(self.names)}
        self.values, self.weights = values, weights

    def column(self, name: str) -> np.ndarray:
        try:
            return self.values[:, self._col[name]]
        except KeyError:
            raise InputError("name", f"is not a quantity of this posterior ({', '.join(self.names)})", name) from None

    def mean(self, name: str) -> float:
        x = self.column(name)
        ok = np.isfinite(x)
        return float(np.sum(self.weights[ok] * x[ok]) / np.sum(self.weights[ok]))

    def std(self, name: str) -> float:
        x = self.column(name)
        ok = np.isfinite(x)
        w = self.weights[ok] / np.sum(self.weights[ok])
        m = np.sum(w * x[ok])
        return float(math.sqrt(max(0.0, np.sum(w * (x[ok] - m) ** 2))))

    def quantile(self, name: str, q):
        out = weighted_quantile(self.column(name), self.weights, q)
        return float(out) if np.ndim(q) == 0 else out

    def cdf(self, name: str, value: float) -> float:
        x = self.column(name)
        ok = np.isfinite(x)
        w = self.weights[ok] / self.weights[ok].sum()
        return float(np.sum(w * (x[ok] < value)) + 0.5 * np.sum(w * (x[ok] == value)))

    def samples(self, k: int, *, resample: bool, seed: int) -> dict:
        if not resample:
            out = {n: self.values[:, j].copy() for n, j in self._col.items()}
            out["weight"] = self.weights / self.weights.sum()
            return out
        if k < 1:
            raise InputError("k", "must be >= 1", k)
        rng = np.random.default_rng(seed)
        c = np.cumsum(self.weights / self.weights.sum())
        idx = np.minimum(np.searchsorted(c, (np.arange(k) + rng.random()) / k), len(c) - 1)
        rng.shuffle(idx)
        return {n: self.values[idx, j] for n, j in self._col.items()}


class IslandDraws(_KeptDraws):
    """The tempered engine's draws: ``islands`` equal runs of records, ``island_weights`` the
    weights within each island, ``log_z`` the islands' log evidence; ESS and the largest
    weight are those of ``system_weights`` (the tempered system's at β = 1: kept sweeps are
    correlated draws, whose gain shows in the islands' standard errors, not there)."""

    engine = "tempered"

    def __init__(self, names, values, weights, *, island_weights, islands: int, log_z, system_weights=None):
        super().__init__(names, values, weights)
        self._island_w, self.islands = island_weights, islands
        sw = weights if system_weights is None else system_weights
        s, s2 = sw.sum(), (sw**2).sum()
        self.ess = float(s * s / s2) if s2 > 0 else 0.0
        self.max_weight = float(sw.max() / s) if s > 0 else 1.0
        r = np.exp(log_z - np.max(log_z))
        self.log_evidence = float(np.max(log_z) + math.log(r.mean())) if np.isfinite(log_z).any() else -math.inf
        self.log_evidence_se = float(r.std(ddof=1) / math.sqrt(islands) / r.mean()) if islands > 1 and r.mean() > 0 else math.nan

    def _slices(self):
        n = len(self.weights) // self.islands
        for g in range(self.islands):
            yield slice(g * n, (g + 1) * n)

    def mean_se(self, name: str) -> float:
        """The spread of the islands' means."""
        x = self.column(name)
        m = []
        for s in self._slices():
            w, xs = self._island_w[s], x[s]
            ok = np.isfinite(xs) & (w > 0)
            m.append(np.sum(w[ok] * xs[ok]) / np.sum(w[ok]))
        return float(np.std(m, ddof=1) / math.sqrt(self.islands)) if self.islands > 1 else math.nan

    def quantile_se(self, name: str, q):
        """The spread of the islands' quantiles."""
        x = self.column(name)
        est = np.array([weighted_quantile(x[s], self._island_w[s], np.atleast_1d(q)) for s in self._slices()])
        se = est.std(axis=0, ddof=1) / math.sqrt(self.islands) if self.islands > 1 else np.full(np.size(q), np.nan)
        return _scalar_or_array(se, q)

    def warnings(self) -> list:
        return []

    def degenerate(self) -> bool:
        return False

    def describe(self, particles: int, prior_ess: float, info: Mapping) -> tuple[str, str, str]:
        return (
            f"{particles:,} particles in {self.islands} islands",
            f"ESS {self.ess:,.0f} (prior proposals alone: {prior_ess:,.1f})",
            f"; tempering stages {len(info.get('betas', [])) - 1}",
        )


class WeightedDraws(_KeptDraws):
    """A weighted engine's draws: the exact statistics ``stats`` of every proposal for the
    quantities it follows, the kept proposals (``values``, ``weights``) for the others;
    ``engine`` "weighted" (the forward engine's proposals) or "fitted" (a fitted mixture's)."""

    islands = 1

    def __init__(self, names, values, weights, *, stats: WeightedStats, engine: str = "weighted"):
        super().__init__(names, values, weights)
        self.engine = engine
        self.weighted = stats
        acc = stats.acc
        self.ess = float(acc.ess)
        self.max_weight = float(acc.largest_fraction) if acc.weight_sum > 0 else 1.0
        self.log_evidence, self.log_evidence_se = stats.log_evidence, stats.log_evidence_se

    def _followed(self, name: str) -> Optional[int]:
        """The weighted engine's column of ``name``, when it follows it."""
        assert self.weighted is not None
        return self.weighted.columns.get(name)

    def mean(self, name: str) -> float:
        k = self._followed(name)
        return super().mean(name) if k is None else float(self._acc.mean(k))

    def std(self, name: str) -> float:
        k = self._followed(name)
        return super().std(name) if k is None else float(self._acc.std(k))

    def quantile(self, name: str, q):
        k = self._followed(name)
        if k is None:
            return super().quantile(name, q)
        out = np.array([self._acc.quantile(k, float(v)) for v in np.atleast_1d(q)])
        return _scalar_or_array(out, q)

    def cdf(self, name: str, value: float) -> float:
        """For a followed quantity, from the weighted engine's histogram."""
        k = self._followed(name)
        return super().cdf(name, value) if k is None else float(self._acc.cdf(k, float(value)))

    @property
    def _acc(self):
        assert self.weighted is not None
        return self.weighted.acc

    def _delta_var(self, x: np.ndarray, h: np.ndarray, followed: bool) -> float:
        """The Monte Carlo variance of a self-normalized estimate whose influence on proposal i
        is h_i (x_i - mean for a mean, 1[x_i <= x_q] - q for a quantile's probability):
        Σ w² h² / (Σ w)² over the M proposals it averages, estimated from the kept proposals
        (M of every proposal for a quantity it follows, the kept K for others)."""
        ok = np.isfinite(x) & np.isfinite(h)
        w = self.weights[ok]
        sw = w.sum()
        if not sw > 0:
            return math.nan
        k = len(self.weights)
        m = self._acc.n if followed else k
        return float(k * np.sum(w**2 * h[ok] ** 2) / (sw * sw) / m)

    def mean_se(self, name: str) -> float:
        """The delta method."""
        x = self.column(name)
        return math.sqrt(self._delta_var(x, x - self.mean(name), self._followed(name) is not None))

    def quantile_se(self, name: str, q):
        """The delta method's error of the probability below the quantile over the density
        there, from the quantiles at q ± δ (δ = min(0.02, q/2, (1 - q)/2)); NaN at q = 0 and 1."""
        x, followed = self.column(name), self._followed(name) is not None
        qs = np.atleast_1d(np.asarray(q, dtype=float))
        xq = np.atleast_1d(self.quantile(name, qs))
        out = np.full(qs.shape, math.nan)
        for j, (p, v) in enumerate(zip(qs, xq)):
            d = min(0.02, p / 2, (1 - p) / 2)
            if d > 0:
                spread = (self.quantile(name, p + d) - self.quantile(name, p - d)) / (2 * d)
                out[j] = math.sqrt(self._delta_var(x, (x <= v) - p, followed)) * spread
        return _scalar_or_array(out, q)

    def warnings(self) -> list:
        saturated = self._acc.saturated
        if not saturated:
            return []
        return [
            f"{saturated:,} proposals' weight exceeded the reference (the best of the kept "
            "proposals') by more than a factor of 1024 (e^6.9) and their weights were clamped"
        ]

    def degenerate(self) -> bool:
        return bool(self._acc.saturated)

    def describe(self, particles: int, prior_ess: float, info: Mapping) -> tuple[str, str, str]:
        n = self._acc.n
        if self.engine == "fitted":
            k = info.get("components", 1)
            return (
                f"{n:,} proposals from a {k}-component mixture fitted after tempering, {particles:,} kept as draws",
                f"ESS {self.ess:,.0f} of {n:,} proposals (prior proposals alone: {prior_ess:,.1f})",
                f"; tempering stages {len(info.get('betas', [])) - 1}",
            )
        return (
            f"weighted engine: {n:,} proposals weighted in place, {particles:,} kept as draws",
            f"ESS {self.ess:,.0f} of {n:,} proposals",
            "",
        )
