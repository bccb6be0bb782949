"""Distributions of uncertain inputs for Monte Carlo studies.

Each distribution validates its parameters on construction (raising
:class:`crashmc.InputError` naming the parameter) and builds the Rust core's typed
distribution with :meth:`core` (``crashmc._core.Dist``); sampling (the random stream and the
quasi-Monte Carlo and sensitivity designs alike) happens in the core. Jointly sampled pairs (a
Gaussian copula with correlation ``rho``, ``crashmc._core.Pair``) and vector inputs (crush
profiles, ``crashmc._core.ProfileSpec``) are described here too.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Union, cast

import numpy as np

from crashmc import _core
from crashmc.errors import InputError

__all__ = [
    "Distribution",
    "Normal",
    "TruncatedNormal",
    "Uniform",
    "Triangular",
    "LogNormal",
    "Empirical",
    "Correlated",
    "BarrierLine",
    "EnergyLine",
    "Profile",
    "Value",
]


def _finite(name: str, v: Any) -> float:
    """``v`` as a finite float; anything else is an :class:`crashmc.InputError` naming ``name``."""
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise InputError(name, "must be a real number", v) from None
    if not math.isfinite(f):
        raise InputError(name, "must be finite", v)
    return f


def _reals(name: str, v: Any) -> np.ndarray:
    """``v`` as a float array; a value that is not real numbers (text, a ragged list) is an
    :class:`crashmc.InputError` naming ``name``."""
    try:
        return np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, "must be real numbers (a rectangular list of them)", v) from None


class Distribution:
    """Base class: a scalar input's distribution."""

    def core(self) -> _core.Dist:  # pragma: no cover - abstract
        """The Rust core's distribution."""
        raise NotImplementedError

    def _key(self) -> tuple[str, list[float]]:  # pragma: no cover - abstract
        """(kind, parameters): the form hashed into a study's fingerprint (checkpoints)."""
        raise NotImplementedError

    def frozen(self) -> Any:  # pragma: no cover - abstract
        """The same distribution in scipy.stats (None for a point mass)."""
        raise NotImplementedError

    def center(self) -> float:  # pragma: no cover - abstract
        """The value a case file's own value must equal: the mean, mode or median parameter."""
        raise NotImplementedError

    def mean_value(self) -> float:
        """The distribution's mean."""
        f = self.frozen()
        return self.center() if f is None else float(f.mean())

    def ppf(self, q: float) -> float:
        """The q-quantile."""
        f = self.frozen()
        return self.center() if f is None else float(f.ppf(q))


def outside(d: Distribution, lo: float, hi: float) -> float:
    """The probability that ``d`` falls outside [lo, hi] (a point mass on an end counts as
    inside): how much of a study's input would be invalid there."""
    if isinstance(d, Empirical):
        data = np.asarray(d.data)
        return float(np.mean((data < lo) | (data > hi)))
    frozen = d.frozen()
    if frozen is None:  # a point mass
        x = d.center()
        return 0.0 if lo <= x <= hi else 1.0
    return float(frozen.cdf(lo) + frozen.sf(hi)) if math.isfinite(lo) or math.isfinite(hi) else 0.0


def core_dist(v) -> _core.Dist:
    """The core's distribution of a constant (float) or a Distribution."""
    return v.core() if isinstance(v, Distribution) else _core.Dist.const(float(v))


def dist_key(v) -> tuple[str, list[float]]:
    """The fingerprint form of a constant (float) or a Distribution."""
    return v._key() if isinstance(v, Distribution) else ("const", [float(v)])


@dataclass(frozen=True)
class Normal(Distribution):
    """Normal(mean, sd), sd ≥ 0."""

    mean: float
    sd: float

    def __post_init__(self):
        object.__setattr__(self, "mean", _finite("mean", self.mean))
        object.__setattr__(self, "sd", _finite("sd", self.sd))
        if self.sd < 0:
            raise InputError("sd", "must be >= 0", self.sd)

    def core(self):
        return _core.Dist.normal(self.mean, self.sd)

    def frozen(self):
        from scipy import stats

        return stats.norm(self.mean, self.sd) if self.sd > 0 else None

    def center(self):
        return self.mean

    def _key(self):
        return ("normal", [self.mean, self.sd])


@dataclass(frozen=True)
class TruncatedNormal(Distribution):
    """Normal(mean, sd) restricted to [lo, hi]; sd > 0, lo < hi."""

    mean: float
    sd: float
    lo: float = -math.inf
    hi: float = math.inf

    def __post_init__(self):
        object.__setattr__(self, "mean", _finite("mean", self.mean))
        object.__setattr__(self, "sd", _finite("sd", self.sd))
        if not self.sd > 0:
            raise InputError("sd", "must be > 0", self.sd)
        if math.isnan(self.lo) or math.isnan(self.hi) or not self.lo < self.hi:
            raise InputError("lo", f"must be < hi ({self.hi})", self.lo)

    def core(self):
        return _core.Dist.truncated_normal(self.mean, self.sd, float(self.lo), float(self.hi))

    def frozen(self):
        from scipy import stats

        a, b = (self.lo - self.mean) / self.sd, (self.hi - self.mean) / self.sd
        return stats.truncnorm(a, b, loc=self.mean, scale=self.sd)

    def center(self):
        return self.mean

    def _key(self):
        return ("truncnormal", [self.mean, self.sd, float(self.lo), float(self.hi)])


@dataclass(frozen=True)
class Uniform(Distribution):
    """Uniform on [lo, hi], lo ≤ hi."""

    lo: float
    hi: float

    def __post_init__(self):
        object.__setattr__(self, "lo", _finite("lo", self.lo))
        object.__setattr__(self, "hi", _finite("hi", self.hi))
        if self.lo > self.hi:
            raise InputError("lo", f"must be <= hi ({self.hi})", self.lo)

    def core(self):
        return _core.Dist.uniform(self.lo, self.hi)

    def frozen(self):
        from scipy import stats

        return stats.uniform(self.lo, self.hi - self.lo) if self.hi > self.lo else None

    def center(self):
        return 0.5 * (self.lo + self.hi)

    def _key(self):
        return ("uniform", [self.lo, self.hi])


@dataclass(frozen=True)
class Triangular(Distribution):
    """Triangular on [lo, hi] with peak at mode."""

    lo: float
    mode: float
    hi: float

    def __post_init__(self):
        for k in ("lo", "mode", "hi"):
            object.__setattr__(self, k, _finite(k, getattr(self, k)))
        if not self.lo <= self.mode <= self.hi:
            raise InputError("mode", f"must lie in [lo, hi] = [{self.lo}, {self.hi}]", self.mode)

    def core(self):
        return _core.Dist.triangular(self.lo, self.mode, self.hi)

    def frozen(self):
        from scipy import stats

        w = self.hi - self.lo
        return stats.triang((self.mode - self.lo) / w, loc=self.lo, scale=w) if w > 0 else None

    def center(self):
        return self.mode

    def _key(self):
        return ("triangular", [self.lo, self.mode, self.hi])


@dataclass(frozen=True)
class LogNormal(Distribution):
    """exp(Normal(mu, sigma)); see :meth:`from_mean_sd` for the variable's own mean and sd."""

    mu: float
    sigma: float

    def __post_init__(self):
        object.__setattr__(self, "mu", _finite("mu", self.mu))
        object.__setattr__(self, "sigma", _finite("sigma", self.sigma))
        if self.sigma < 0:
            raise InputError("sigma", "must be >= 0", self.sigma)
        if abs(self.mu) > 700:  # exp(mu) leaves the float64 range
            raise InputError(
                "mu",
                f"is the log of the median (exp(mu) overflows): for a median of {self.mu:g} give mu = log({self.mu:g}) "
                "or use LogNormal.from_median",
                self.mu,
            )

    @classmethod
    def from_median(cls, median: float, sigma: float) -> "LogNormal":
        """The log-normal of ``median`` (the variable's own unit) and log-space ``sigma``."""
        if not median > 0:
            raise InputError("median", "must be > 0 for a log-normal", median)
        return cls(math.log(median), sigma)

    @classmethod
    def from_mean_sd(cls, mean: float, sd: float) -> "LogNormal":
        if not mean > 0:
            raise InputError("mean", "must be > 0 for a log-normal", mean)
        if not sd >= 0:
            raise InputError("sd", "must be >= 0", sd)
        s2 = math.log1p((sd / mean) ** 2)
        return cls(math.log(mean) - 0.5 * s2, math.sqrt(s2))

    def core(self):
        return _core.Dist.lognormal(self.mu, self.sigma)

    def frozen(self):
        from scipy import stats

        return stats.lognorm(self.sigma, scale=math.exp(self.mu)) if self.sigma > 0 else None

    def center(self):
        return math.exp(self.mu)

    def _key(self):
        return ("lognormal", [self.mu, self.sigma])


@dataclass(frozen=True)
class Empirical(Distribution):
    """Resampled uniformly (with replacement) from measured data."""

    data: tuple = field()

    def __init__(self, data):
        arr = _reals("data", data).ravel()
        if arr.size == 0:
            raise InputError("data", "must not be empty", list(arr))
        if not np.isfinite(arr).all():
            raise InputError("data", "must be finite", "non-finite values")
        object.__setattr__(self, "data", tuple(np.sort(arr).tolist()))

    def core(self):
        return _core.Dist.empirical(list(self.data))

    def frozen(self):
        return None

    def center(self):
        return float(np.median(self.data))

    def ppf(self, q: float) -> float:
        return float(np.quantile(self.data, q))

    def mean_value(self) -> float:
        return float(np.mean(self.data))

    def _key(self):
        return ("empirical", list(self.data))


Value = Union[float, int, Distribution]


def as_distribution(name: str, v) -> Distribution | float:
    """A constant (float) or a Distribution; anything else is an :class:`crashmc.InputError`
    naming the input (as :mod:`crashmc.infer` evidence reports it)."""
    if isinstance(v, Distribution):
        return v
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise InputError(name, "must be a number or a crashmc.mc distribution", v)
    return _finite(name, v)


def _rho(rho) -> float:
    r = _finite("rho", rho)
    if not -1.0 <= r <= 1.0:
        raise InputError("rho", "must be in [-1, 1]", rho)
    return r


@dataclass(frozen=True)
class Correlated:
    """Two inputs sampled jointly: marginals ``first`` and ``second`` on a Gaussian copula with
    normal-score correlation ``rho`` (for two normals, their Pearson correlation). Use it as the
    value of a pair key: ``inputs[("A1", "B1")] = Correlated(Normal(..), Normal(..), rho=0.8)``."""

    first: Value
    second: Value
    rho: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "first", as_distribution("first", self.first))
        object.__setattr__(self, "second", as_distribution("second", self.second))
        object.__setattr__(self, "rho", _rho(self.rho))

    map_kind = "identity"

    @property
    def map_params(self) -> tuple[float, float]:
        return (0.0, 0.0)

    def core(self, a: str, b: str) -> _core.Pair:
        """The core's pair setting inputs ``a`` and ``b``."""
        return _core.Pair.correlated(a, b, core_dist(self.first), core_dist(self.second), rho=self.rho)


@dataclass(frozen=True)
class BarrierLine(Correlated):
    """Stiffness (A, B) sampled as a barrier line "impact speed = b0 + b1 · crush" (docs/model.md §7):
    b0 (m/s) and b1 (1/s) jointly, for a test vehicle of ``mass`` (kg) and crush ``width`` (m).
    Use as ``inputs[("A1", "B1")] = BarrierLine(b0=Normal(..), b1=Normal(..), mass=.., width=..)``."""

    def __init__(self, b0: Value, b1: Value, *, mass: float, width: float, rho: float = 0.0):
        super().__init__(b0, b1, rho)
        m, w = _finite("mass", mass), _finite("width", width)
        if not m > 0:
            raise InputError("mass", "must be > 0", mass)
        if not w > 0:
            raise InputError("width", "must be > 0", width)
        self.mass: float
        self.width: float
        object.__setattr__(self, "mass", m)
        object.__setattr__(self, "width", w)

    map_kind = "barrier"

    @property
    def map_params(self) -> tuple[float, float]:
        return (self.mass, self.width)

    def core(self, a: str, b: str) -> _core.Pair:
        return _core.Pair.barrier_line(
            a, b, core_dist(self.first), core_dist(self.second), rho=self.rho, mass=self.mass, width=self.width
        )


@dataclass(frozen=True)
class EnergyLine(Correlated):
    """Stiffness (A, B) sampled as the crash-energy line "sqrt(2E/L) = d0 + d1 c" (docs/model.md §7)."""

    def __init__(self, d0: Value, d1: Value, *, rho: float = 0.0):
        super().__init__(d0, d1, rho)

    map_kind = "energy_line"

    def core(self, a: str, b: str) -> _core.Pair:
        return _core.Pair.energy_line(a, b, core_dist(self.first), core_dist(self.second), rho=self.rho)


@dataclass(frozen=True)
class Profile:
    """A sampled crush profile (or profile positions): point j is
    ``mean[j] + sd[j] z_j + offset_sd z_0`` with independent standard normals; ``sd`` is a
    scalar or one value per point. Sampled depths are clipped at 0."""

    mean: Union[Sequence[float], np.ndarray]
    sd: Union[float, Sequence[float], np.ndarray] = 0.0
    offset_sd: float = 0.0

    def __post_init__(self):
        mean = _reals("mean", self.mean)
        if mean.ndim != 1 or mean.size < 2:
            raise InputError("mean", "must be a 1-D profile of at least 2 points", self.mean)
        sd = _reals("sd", self.sd)
        if sd.ndim == 0:
            sd = np.broadcast_to(sd, mean.shape)
        if sd.shape != mean.shape:
            raise InputError("sd", f"must be a scalar or have {mean.size} points like mean", self.sd)
        if not (np.isfinite(mean).all() and np.isfinite(sd).all()):
            raise InputError("mean", "and sd must be finite", self.mean)
        if (sd < 0).any():
            raise InputError("sd", "must be >= 0", self.sd)
        off = _finite("offset_sd", self.offset_sd)
        if off < 0:
            raise InputError("offset_sd", "must be >= 0", off)
        object.__setattr__(self, "mean", tuple(mean.tolist()))
        object.__setattr__(self, "sd", tuple(sd.tolist()))
        object.__setattr__(self, "offset_sd", off)

    def core(self, clip_zero: bool) -> _core.ProfileSpec:
        """The core's profile; ``clip_zero`` for crush depths."""
        sd = cast("tuple[float, ...]", self.sd)  # __post_init__ made it one value per point
        return _core.ProfileSpec(list(self.mean), list(sd), self.offset_sd, clip_zero)
