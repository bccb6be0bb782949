"""The posterior of a reconstruction: weighted particles, their Monte Carlo errors (from the
independent islands), the log evidence and the evidence checks (docs/model.md §13)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from crashmc.errors import InputError
from crashmc.infer.tension import Tension

#: A check is flagged when the observed value falls outside this central posterior
#: predictive probability (two-sided 1 % each side).
CHECK_TAIL = 0.01
#: Failure thresholds: ESS below this many samples, or one sample above this weight.
MIN_ESS = 200
MAX_WEIGHT = 0.05


@dataclass(frozen=True)
class Check:
    """One evidence item's posterior predictive check: ``quantile`` is where the observed
    value falls in the posterior predictive distribution (its model value plus the stated
    error), ``prior_quantile`` the same under the prior; ``flagged`` when the posterior
    cannot reach the observation (quantile outside [CHECK_TAIL, 1 - CHECK_TAIL]).
    For bounds, ``quantile`` is the prior probability of the bounds."""

    item: str
    quantity: str
    quantile: float
    prior_quantile: float
    flagged: bool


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


class StreamStats:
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


class Posterior:
    """Weighted posterior particles of a reconstruction (see :func:`crashmc.infer.run`).

    ``mean``, ``std``, ``quantile`` of any input, output, evidence input or derived value
    (``names``); ``mean_se``, ``quantile_se`` their Monte Carlo errors (from the islands of the
    tempered engine, by the delta method for the weighted engine, ``stream``);
    ``ess``, ``log_evidence`` (natural log, unnormalized Gaussian factors as in §13) and
    ``log_evidence_se``; ``checks``; ``ok`` and ``warnings`` report failure: ``flagged`` when a
    check or the simulated-evidence test (``tension``, :mod:`crashmc.infer.tension`) flags the
    run, ``flags()`` their names, ``pulling`` the item that pulls."""

    def __init__(
        self,
        *,
        model: str,
        names: Sequence[str],
        values: np.ndarray,
        weights: np.ndarray,
        island_weights: np.ndarray,
        islands: int,
        log_z: np.ndarray,
        checks: list,
        info: dict,
        prior_values: np.ndarray,
        evals: int,
        particles: int,
        seed: int,
        labels: Sequence[str],
        prior_ess: float,
        input_names: Sequence[str],
        output_names: Sequence[str],
        system_weights: Optional[np.ndarray] = None,
        stream: Optional[StreamStats] = None,
    ):
        self.model = model
        self.names = tuple(names)
        self._col = {n: k for k, n in enumerate(self.names)}
        self._values = values
        self._prior = prior_values
        self.weights = weights
        self._island_w = island_weights
        self.islands = islands
        self._log_z = log_z
        self.checks = checks
        self.info = info
        self.evals = evals
        self.particles = particles
        self.seed = seed
        self.labels = tuple(labels)
        self.prior_ess = float(prior_ess)
        self.input_names = tuple(input_names)
        self.output_names = tuple(output_names)
        #: records the estimates average over: the particles, or the states of the sweeps kept at β = 1
        self.draws = len(weights)
        # ESS and the largest weight are the tempered system's at β = 1 (kept sweeps are
        # correlated draws: their gain shows in the islands' standard errors, not here)
        sw = weights if system_weights is None else system_weights
        s, s2 = sw.sum(), (sw**2).sum()
        self.ess = float(s * s / s2) if s2 > 0 else 0.0
        self.max_weight = float(sw.max() / s) if s > 0 else 1.0
        g = log_z - np.max(log_z)
        r = np.exp(g)
        self.log_evidence = float(np.max(log_z) + math.log(r.mean())) if np.isfinite(log_z).any() else -math.inf
        self.log_evidence_se = float(r.std(ddof=1) / math.sqrt(islands) / r.mean()) if islands > 1 and r.mean() > 0 else math.nan
        #: the weighted engine's statistics of every proposal (None for a tempered run)
        self.stream = stream
        self.warnings = []
        #: the plausibility warnings of the prior's inputs (crashmc.PlausibilityWarning)
        self.plausibility_warnings: list = []
        if stream is not None:
            acc = stream.acc
            self.ess = float(acc.ess)
            self.prior_ess = self.ess  # the proposals are the prior's: their ESS is the run's
            self.max_weight = float(acc.largest_fraction) if acc.weight_sum > 0 else 1.0
            self.log_evidence, self.log_evidence_se = stream.log_evidence, stream.log_evidence_se
            if acc.saturated:
                self.warnings.append(
                    f"{acc.saturated:,} proposals' likelihood exceeded the reference (the best of the kept "
                    "proposals) by more than a factor of 1024 (e^6.9) and their weights were clamped"
                )
        if self.ess < MIN_ESS:
            self.warnings.append(f"low effective sample size: ESS = {self.ess:.0f} < {MIN_ESS}")
        if self.max_weight > MAX_WEIGHT:
            self.warnings.append(f"weights dominated by a few samples: the largest holds {self.max_weight:.1%}")
        if info.get("budget_exhausted"):
            self.warnings.append("the evaluation budget n ran out before tempering reached the posterior; increase n")
        acc = info.get("acceptance") or []
        if acc and acc[-1] < 0.02:
            self.warnings.append(f"the Metropolis moves barely mixed (acceptance {acc[-1]:.3f})")
        if islands > 1 and self.log_evidence_se > 1.0:
            self.warnings.append(f"the islands disagree (log evidence se {self.log_evidence_se:.2f})")
        flagged = [c for c in checks if c.flagged]
        if flagged:
            self.warnings.append(
                "evidence contradicts the model: "
                + ", ".join(f"{c.item} ({c.quantity}, predictive quantile {c.quantile:.2g})" for c in flagged)
            )
        #: True when the run is usable: enough effective samples, no dominant weight, budget met
        self.degenerate = (
            self.ess < MIN_ESS
            or self.max_weight > MAX_WEIGHT
            or bool(info.get("budget_exhausted"))
            or bool(stream is not None and stream.acc.saturated)
        )
        self.contradiction = bool(flagged)
        #: the simulated-evidence test (crashmc.infer.tension), None when it does not apply
        self.tension: Optional[Tension] = None
        #: True when a check or the simulated-evidence test flags the run
        self.flagged = self.contradiction
        #: the label of the evidence item that pulls hardest against the model (flagged runs)
        self.pulling: Optional[str] = min(flagged, key=lambda c: min(c.quantile, 1 - c.quantile)).item if flagged else None
        self.ok = not (self.degenerate or self.flagged)

    def set_tension(self, t: Optional[Tension]) -> None:
        """Records the simulated-evidence test: a flag of its own, warnings naming the item that pulls."""
        self.tension = t
        if t is None or not t.flagged:
            return
        self.warnings.extend(t.reasons())
        self.flagged = True
        if self.pulling is None:
            self.pulling = t.pull
        self.ok = False

    def flags(self) -> list:
        """The names of the flags that are set: "contradiction" (a check), "low_evidence",
        "prior_ess_collapse", "pressed_against_prior_bound" (the simulated-evidence test) and
        "degenerate" (the sampler's diagnostics)."""
        out = ["contradiction"] if self.contradiction else []
        t = self.tension
        if t is not None:
            out += ["low_evidence"] * t.low_evidence + ["prior_ess_collapse"] * t.ess_collapse
            out += ["pressed_against_prior_bound"] * bool(t.pressed)
        return out + ["degenerate"] * self.degenerate

    @property
    def engine(self) -> str:
        """ "tempered" (sequential Monte Carlo) or "weighted" (the forward engine's proposals
        weighted in place)."""
        return "tempered" if self.stream is None else "weighted"

    # ---- statistics ------------------------------------------------------------------------
    def _column(self, name: str) -> np.ndarray:
        try:
            return self._values[:, self._col[name]]
        except KeyError:
            raise InputError("name", f"is not a quantity of this posterior ({', '.join(self.names)})", name) from None

    def _streamed(self, name: str) -> Optional[tuple[Any, int]]:
        """The weighted engine's statistics and column of ``name``, when it follows it."""
        k = None if self.stream is None else self.stream.columns.get(name)
        return None if self.stream is None or k is None else (self.stream.acc, k)

    def mean(self, name: str) -> float:
        streamed = self._streamed(name)
        if streamed is not None:
            acc, k = streamed
            return float(acc.mean(k))
        x = self._column(name)
        ok = np.isfinite(x)
        return float(np.sum(self.weights[ok] * x[ok]) / np.sum(self.weights[ok]))

    def std(self, name: str) -> float:
        streamed = self._streamed(name)
        if streamed is not None:
            acc, k = streamed
            return float(acc.std(k))
        x = self._column(name)
        ok = np.isfinite(x)
        w = self.weights[ok] / np.sum(self.weights[ok])
        m = np.sum(w * x[ok])
        return float(math.sqrt(max(0.0, np.sum(w * (x[ok] - m) ** 2))))

    def quantile(self, name: str, q):
        if not np.all((np.asarray(q) >= 0) & (np.asarray(q) <= 1)):
            raise InputError("q", "must be probabilities in [0, 1]", q)
        streamed = self._streamed(name)
        if streamed is not None:
            acc, k = streamed
            out = np.array([acc.quantile(k, float(v)) for v in np.atleast_1d(q)])
            return float(out[0]) if np.ndim(q) == 0 else out
        out = weighted_quantile(self._column(name), self.weights, q)
        return float(out) if np.ndim(q) == 0 else out

    def prior_quantile(self, name: str, q):
        x = self._prior[:, self._col[name]] if name in self._col else self._column(name)
        out = weighted_quantile(x, np.ones_like(x), q)
        return float(out) if np.ndim(q) == 0 else out

    def prior_mean(self, name: str) -> float:
        x = self._prior[:, self._col[name]]
        return float(np.nanmean(x))

    def _islands(self):
        n = len(self.weights) // self.islands
        for g in range(self.islands):
            yield slice(g * n, (g + 1) * n)

    def _delta_var(self, x: np.ndarray, h: np.ndarray, streamed: bool) -> float:
        """The weighted engine's Monte Carlo variance of a self-normalized estimate whose
        influence on proposal i is h_i (x_i - mean for a mean, 1[x_i <= x_q] - q for a
        quantile's probability): Σ w² h² / (Σ w)² over the M proposals it averages, estimated
        from the kept proposals (M of the stream for a quantity it follows, the kept K for
        others)."""
        ok = np.isfinite(x) & np.isfinite(h)
        w = self.weights[ok]
        sw = w.sum()
        if not sw > 0:
            return math.nan
        k = len(self.weights)
        m = self.stream.acc.n if self.stream is not None and streamed else k
        return float(k * np.sum(w**2 * h[ok] ** 2) / (sw * sw) / m)

    def mean_se(self, name: str) -> float:
        """Monte Carlo standard error of the posterior mean: the spread of the islands' means
        (tempered engine), or the delta method (weighted engine)."""
        if self.stream is not None:
            x = self._column(name)
            return math.sqrt(self._delta_var(x, x - self.mean(name), self._streamed(name) is not None))
        x = self._column(name)
        m = []
        for s in self._islands():
            w, xs = self._island_w[s], x[s]
            ok = np.isfinite(xs) & (w > 0)
            m.append(np.sum(w[ok] * xs[ok]) / np.sum(w[ok]))
        return float(np.std(m, ddof=1) / math.sqrt(self.islands)) if self.islands > 1 else math.nan

    def quantile_se(self, name: str, q) -> np.ndarray | float:
        """Monte Carlo standard error of quantiles: the spread of the islands' estimates
        (tempered engine), or (weighted engine) the delta method's error of the probability
        below the quantile over the density there, from the quantiles at q ± δ
        (δ = min(0.02, q/2, (1 - q)/2)); NaN at q = 0 and 1 (the extremes)."""
        if self.stream is not None:
            x, streamed = self._column(name), self._streamed(name) is not None
            qs = np.atleast_1d(np.asarray(q, dtype=float))
            xq = np.atleast_1d(self.quantile(name, qs))
            out = np.full(qs.shape, math.nan)
            for j, (p, v) in enumerate(zip(qs, xq)):
                d = min(0.02, p / 2, (1 - p) / 2)
                if d > 0:
                    spread = (self.quantile(name, p + d) - self.quantile(name, p - d)) / (2 * d)
                    out[j] = math.sqrt(self._delta_var(x, (x <= v) - p, streamed)) * spread
            return float(out[0]) if np.ndim(q) == 0 else out
        x = self._column(name)
        est = np.array([weighted_quantile(x[s], self._island_w[s], np.atleast_1d(q)) for s in self._islands()])
        se = est.std(axis=0, ddof=1) / math.sqrt(self.islands) if self.islands > 1 else np.full(np.size(q), np.nan)
        return float(se[0]) if np.ndim(q) == 0 else se

    def cdf(self, name: str, value: float) -> float:
        """Posterior probability that ``name`` is below ``value`` (ties count half; for the
        weighted engine's quantities, from its histogram)."""
        streamed = self._streamed(name)
        if streamed is not None:
            acc, k = streamed
            return float(acc.cdf(k, float(value)))
        x = self._column(name)
        ok = np.isfinite(x)
        w = self.weights[ok] / self.weights[ok].sum()
        return float(np.sum(w * (x[ok] < value)) + 0.5 * np.sum(w * (x[ok] == value)))

    # ---- samples and exports ---------------------------------------------------------------
    def samples(self, k: Optional[int] = None, *, resample: bool = True, seed: int = 0) -> dict:
        """``k`` posterior samples: equally weighted (systematic resampling with ``seed``), or with
        ``resample=False`` the weighted particles themselves (``k`` ignored) with a "weight"
        column."""
        if not resample:
            out = {n: self._values[:, j].copy() for n, j in self._col.items()}
            out["weight"] = self.weights / self.weights.sum()
            return out
        k = self.particles if k is None else int(k)
        if k < 1:
            raise InputError("k", "must be >= 1", k)
        rng = np.random.default_rng(seed)
        c = np.cumsum(self.weights / self.weights.sum())
        idx = np.minimum(np.searchsorted(c, (np.arange(k) + rng.random()) / k), len(c) - 1)
        rng.shuffle(idx)
        return {n: self._values[idx, j] for n, j in self._col.items()}

    def to_pandas(self, k: Optional[int] = None, *, resample: bool = False, seed: int = 0):
        """The particles as a DataFrame (a "weight" column), or ``k`` resampled rows."""
        import pandas as pd

        return pd.DataFrame(self.samples(k, resample=resample, seed=seed))

    def to_arviz(self, k: Optional[int] = None, *, seed: int = 0):
        """ArviZ InferenceData: ``posterior`` (equally weighted resample, one chain per island is
        not meaningful after resampling, so one chain of ``k`` draws), ``prior`` (the prior
        particles) and ``sample_stats`` (the log evidence, ESS)."""
        import arviz as az

        def clean(d):
            return {n.replace(".", "_"): np.asarray(v)[None, :] for n, v in d.items() if np.isfinite(np.asarray(v)).any()}

        post = clean(self.samples(k, seed=seed))
        prior = clean({n: self._prior[:, j] for n, j in self._col.items()})
        return az.from_dict(
            posterior=post,
            prior=prior,
            attrs={
                "log_evidence": self.log_evidence,
                "log_evidence_se": self.log_evidence_se,
                "ess": self.ess,
                "model": self.model,
                "evals": self.evals,
            },
        )

    # ---- summary ---------------------------------------------------------------------------
    def summary_names(self) -> list:
        want = ["v1", "v2", "delta_v1", "delta_v2", "pdof_x", "e", "energy_loss", "energy", "crush_energy"]
        return [n for n in want if n in self._col and np.isfinite(self._column(n)).any()]

    def __str__(self) -> str:
        return self.format()

    def format(self, display: Optional[Callable[[str], tuple[str, Callable[[float], float]]]] = None) -> str:
        """The printed summary; ``display(name)`` gives a quantity's unit label and the map from
        its SI value to the displayed one (default: SI, no unit column)."""
        if self.stream is None:
            engine = f"{self.particles:,} particles in {self.islands} islands"
            ess = f"ESS {self.ess:,.0f} (prior proposals alone: {self.prior_ess:,.1f})"
            stages = f"; tempering stages {len(self.info.get('betas', [])) - 1}"
        else:
            engine = f"weighted engine: {self.stream.acc.n:,} proposals weighted in place, {self.particles:,} kept as draws"
            ess = f"ESS {self.ess:,.0f} of {self.stream.acc.n:,} proposals"
            stages = ""
        names = self.summary_names()
        wn = max([16, *(len(n) + 2 for n in names)])
        lines = [
            f"crashmc reconstruction ({self.model}): {self.evals:,} model evaluations, {engine}, seed {self.seed}",
            f"{ess}; log evidence {self.log_evidence:.3f} ± {self.log_evidence_se:.3f}{stages}",
            "",
            f"{'quantity':<{wn}}{'unit' if display else '':>7}{'prior 5%':>10}{'50%':>10}{'95%':>10}   "
            f"{'post. 5%':>10}{'50%':>10}{'95%':>10}{'mean':>10}",
        ]
        for n in names:
            unit, conv = display(n) if display else ("", float)
            p = [conv(v) for v in self.prior_quantile(n, [0.05, 0.5, 0.95])]
            q = [conv(v) for v in self.quantile(n, [0.05, 0.5, 0.95])]
            lines.append(
                f"{n:<{wn}}{unit:>7}"
                + "".join(f"{v:>10.4g}" for v in p)
                + "   "
                + "".join(f"{v:>10.4g}" for v in q)
                + f"{conv(self.mean(n)):>10.4g}"
            )
        lines.append("")
        lines.append("evidence checks (where the observation falls in the posterior predictive):")
        wi = max([28, *(len(c.item) + 2 for c in self.checks)])
        wq = max([26, *(len(c.quantity) + 2 for c in self.checks)])
        for c in self.checks:
            lines.append(
                f"  {c.item:<{wi}}{c.quantity:<{wq}} quantile {c.quantile:8.4f} (prior {c.prior_quantile:8.4f})"
                + ("   CONTRADICTS THE MODEL" if c.flagged else "")
            )
        t = self.tension
        if t is not None and t.replicates:
            lines.append(
                f"  simulated evidence ({t.replicates} sets from the prior draw): log evidence {t.log_z:.2f} "
                f"(p {t.p_log_z:.3g}), prior ESS {math.exp(t.log_ess):,.1f} (p {t.p_ess:.3g})"
            )
        if self.flagged:
            lines.append("")
            by = "" if self.pulling is None else f"; pulled by {self.pulling}"
            lines.append(f"FLAGGED: {', '.join(f for f in self.flags() if f != 'degenerate')}{by}")
        if self.warnings:
            lines.append("")
            lines.extend(f"WARNING: {w}" for w in self.warnings)
        return "\n".join(lines)

    def __repr__(self) -> str:
        by = "" if self.pulling is None else f", pulled by {self.pulling}"
        flags = f", flagged: {', '.join(self.flags())}{by}" if self.flagged else ""
        return f"<Posterior {self.model}: ESS {self.ess:.0f}, log Z {self.log_evidence:.3f}, ok={self.ok}{flags}>"
