"""The posterior of a reconstruction: its draws (crashmc.infer.draws: weighted particles in
islands, or the weighted engine's statistics and kept proposals), their Monte Carlo errors,
the log evidence and the evidence checks (docs/model.md §13)."""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Optional

import numpy as np

from crashmc.errors import InputError
from crashmc.infer.draws import Draws, WeightedStats, weighted_quantile
from crashmc.infer.tension import Tension

__all__ = ["CHECK_TAIL", "MAX_WEIGHT", "MIN_ESS", "Check", "Posterior", "WeightedStats", "weighted_quantile"]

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


class Posterior:
    """Weighted posterior particles of a reconstruction (see :func:`crashmc.infer.run`).

    ``mean``, ``std``, ``quantile`` of any input, output, evidence input or derived value
    (``names``); ``mean_se``, ``quantile_se`` their Monte Carlo errors (from the islands of the
    tempered engine, by the delta method for the weighted engine, ``weighted``);
    ``ess``, ``log_evidence`` (natural log, unnormalized Gaussian factors as in §13) and
    ``log_evidence_se``; ``checks``; ``ok`` and ``warnings`` report failure: ``flagged`` when a
    check or the simulated-evidence test (``tension``, :mod:`crashmc.infer.tension`) flags the
    run, ``flags()`` their names, ``pulling`` the item that pulls."""

    def __init__(
        self,
        *,
        model: str,
        draws: Draws,
        particles: int,
        prior_values: np.ndarray,
        prior_ess: float,
        checks: list,
        info: dict,
        evals: int,
        seed: int,
        labels: Sequence[str],
        input_names: Sequence[str],
        output_names: Sequence[str],
    ):
        self.model = model
        self._draws = draws
        self.names = draws.names
        self._col = {n: k for k, n in enumerate(self.names)}
        self._prior = prior_values
        self.weights = draws.weights
        self.islands = draws.islands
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
        self.draws = len(self.weights)
        self.ess, self.max_weight = draws.ess, draws.max_weight
        self.log_evidence, self.log_evidence_se = draws.log_evidence, draws.log_evidence_se
        self.warnings = draws.warnings()
        #: the plausibility warnings of the prior's inputs (crashmc.PlausibilityWarning)
        self.plausibility_warnings: list = []
        if self.ess < MIN_ESS:
            self.warnings.append(f"low effective sample size: ESS = {self.ess:.0f} < {MIN_ESS}")
        if self.max_weight > MAX_WEIGHT:
            self.warnings.append(f"weights dominated by a few samples: the largest holds {self.max_weight:.1%}")
        if info.get("budget_exhausted"):
            self.warnings.append("the evaluation budget n ran out before tempering reached the posterior; increase n")
        acc = info.get("acceptance") or []
        if acc and acc[-1] < 0.02:
            self.warnings.append(f"the Metropolis moves barely mixed (acceptance {acc[-1]:.3f})")
        if self.islands > 1 and self.log_evidence_se > 1.0:
            self.warnings.append(f"the islands disagree (log evidence se {self.log_evidence_se:.2f})")
        flagged = [c for c in checks if c.flagged]
        if flagged:
            self.warnings.append(
                "evidence contradicts the model: "
                + ", ".join(f"{c.item} ({c.quantity}, predictive quantile {c.quantile:.2g})" for c in flagged)
            )
        #: True when the run is usable: enough effective samples, no dominant weight, budget met
        self.degenerate = (
            self.ess < MIN_ESS or self.max_weight > MAX_WEIGHT or bool(info.get("budget_exhausted")) or draws.degenerate()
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
        """ "tempered" (sequential Monte Carlo, with kept sweeps at β = 1), "weighted" (the
        forward engine's proposals weighted in place) or "fitted" (proposals from a mixture
        fitted to the tempered posterior)."""
        return self._draws.engine

    @property
    def weighted(self) -> Optional[WeightedStats]:
        """The weighted engine's statistics of every proposal (None for a tempered run)."""
        return self._draws.weighted

    @property
    def stream(self) -> Optional[WeightedStats]:
        """Deprecated name of :attr:`weighted`."""
        warnings.warn("Posterior.stream is deprecated: use Posterior.weighted", DeprecationWarning, stacklevel=2)
        return self._draws.weighted

    # ---- statistics ------------------------------------------------------------------------
    def _column(self, name: str) -> np.ndarray:
        return self._draws.column(name)

    def mean(self, name: str) -> float:
        return self._draws.mean(name)

    def std(self, name: str) -> float:
        return self._draws.std(name)

    def quantile(self, name: str, q):
        if not np.all((np.asarray(q) >= 0) & (np.asarray(q) <= 1)):
            raise InputError("q", "must be probabilities in [0, 1]", q)
        return self._draws.quantile(name, q)

    def prior_quantile(self, name: str, q):
        x = self._prior[:, self._col[name]] if name in self._col else self._column(name)
        out = weighted_quantile(x, np.ones_like(x), q)
        return float(out) if np.ndim(q) == 0 else out

    def prior_mean(self, name: str) -> float:
        x = self._prior[:, self._col[name]]
        return float(np.nanmean(x))

    def mean_se(self, name: str) -> float:
        """Monte Carlo standard error of the posterior mean: the spread of the islands' means
        (tempered engine), or the delta method (weighted engine)."""
        return self._draws.mean_se(name)

    def quantile_se(self, name: str, q) -> np.ndarray | float:
        """Monte Carlo standard error of quantiles: the spread of the islands' estimates
        (tempered engine), or (weighted engine) the delta method's error of the probability
        below the quantile over the density there, from the quantiles at q ± δ
        (δ = min(0.02, q/2, (1 - q)/2)); NaN at q = 0 and 1 (the extremes)."""
        return self._draws.quantile_se(name, q)

    def cdf(self, name: str, value: float) -> float:
        """Posterior probability that ``name`` is below ``value`` (ties count half; for the
        weighted engine's quantities, from its histogram)."""
        return self._draws.cdf(name, value)

    # ---- samples and exports ---------------------------------------------------------------
    def samples(self, k: Optional[int] = None, *, resample: bool = True, seed: int = 0) -> dict:
        """``k`` posterior samples: equally weighted (systematic resampling with ``seed``), or with
        ``resample=False`` the weighted particles themselves (``k`` ignored) with a "weight"
        column."""
        return self._draws.samples(self.particles if k is None else int(k), resample=resample, seed=seed)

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
        engine, ess, stages = self._draws.describe(self.particles, self.prior_ess, self.info)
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


def __getattr__(name: str):
    # deprecated names, kept working with a warning
    if name == "StreamStats":
        import warnings

        warnings.warn("crashmc.infer.posterior.StreamStats is deprecated; use WeightedStats", DeprecationWarning, stacklevel=2)
        return WeightedStats
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
