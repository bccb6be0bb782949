"""MCResult: the statistics of a Monte Carlo study."""

from __future__ import annotations

import warnings
from typing import Any, Optional

import numpy as np

from crashmc.status import Status


class MCResult:
    """Statistics of a study's tracked outputs, in SI units.

    For every output: the number of accepted valid samples (:meth:`count`), :meth:`mean`,
    :meth:`std`, :meth:`min`, :meth:`max`, :meth:`quantile` and :meth:`histogram`. Samples
    whose status is not accepted (by default everything but OK) are counted in
    ``status_counts`` and never enter the statistics.

    Quantiles come from a fixed-range histogram of ``bins`` bins over the pilot range (block 0's
    min..max widened by half its span on each side), interpolated within a bin and clamped to
    the exact min/max: the error is at most one bin width, ``(hi - lo) / bins``
    (:meth:`quantile_resolution`). Means and standard deviations are exact sums, rounded once.
    """

    def __init__(self, plan, acc, *, complete: bool, samples: Optional[dict] = None, runner: str = "local"):
        self._plan = plan
        self._acc = acc
        self._index = {name: k for k, name in enumerate(plan.outputs)}
        self.complete = complete
        self.samples = samples
        #: how the study ran: "local" (this machine), "dask" (a cluster's workers), or the
        #: quasi-Monte Carlo design ("sobol", "lhs")
        self.runner = runner
        #: the plausibility warnings of the study's inputs (crashmc.PlausibilityWarning)
        self.plausibility_warnings: list = []

    # ---- bookkeeping ---------------------------------------------------------------------
    @property
    def engine(self) -> str:
        """Deprecated name of :attr:`runner` (how the study ran, not which engine)."""
        warnings.warn("MCResult.engine is deprecated: use MCResult.runner", DeprecationWarning, stacklevel=2)
        return self.runner

    @property
    def n(self) -> int:
        """Samples drawn (all statuses)."""
        return self._acc.n

    @property
    def n_requested(self) -> int:
        return self._plan.n

    @property
    def seed(self) -> int:
        return self._plan.seed

    @property
    def model(self) -> str:
        return self._plan.model

    @property
    def outputs(self) -> tuple[str, ...]:
        return self._plan.outputs

    @property
    def invalid_inputs(self) -> dict[str, float]:
        """The inputs whose distributions reach outside their valid range (crashmc.fields), with
        the probability of a draw there (beyond 1e-12): what makes the ``invalid_input`` samples (at most
        mc.plan.MAX_OUTSIDE each; a wider one is refused)."""
        from crashmc.mc.distributions import Distribution
        from crashmc.mc.plan import invalid_share

        return {
            name: p
            for name, d in zip(self._plan.input_names, self._plan.scalars)
            if isinstance(d, Distribution) and (p := invalid_share(name, d)) > 1e-12
        }

    @property
    def status_counts(self) -> dict[str, int]:
        """Samples per status name (every sample is counted once)."""
        return {s.name.lower(): c for s, c in zip(Status, self._acc.status_counts)}

    def _k(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"{name!r} is not a tracked output; tracked: {', '.join(self.outputs)}") from None

    # ---- statistics ----------------------------------------------------------------------
    def count(self, name: str) -> int:
        """Accepted samples with a finite value of ``name``."""
        return self._acc.count(self._k(name))

    def mean(self, name: str) -> float:
        return self._acc.mean(self._k(name))

    def std(self, name: str) -> float:
        """Sample standard deviation (n - 1)."""
        return self._acc.std(self._k(name))

    def min(self, name: str) -> float:
        return self._acc.min(self._k(name))

    def max(self, name: str) -> float:
        return self._acc.max(self._k(name))

    def quantile(self, name: str, q):
        """Quantile(s) q in [0, 1]; a float for scalar q, else an array."""
        k = self._k(name)
        qs = np.asarray(q, dtype=float)
        vals = np.array([self._acc.quantile(k, float(x)) for x in qs.ravel()]).reshape(qs.shape)
        return float(vals) if vals.ndim == 0 else vals

    def histogram(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(counts, edges) of the fine histogram; values outside the edges are in
        ``histogram_outside(name)``."""
        counts, lo, hi, _, _ = self._acc.histogram(self._k(name))
        return counts, np.linspace(lo, hi, counts.size + 1)

    def histogram_outside(self, name: str) -> tuple[int, int]:
        """(below, above) the histogram's range."""
        _, _, _, under, over = self._acc.histogram(self._k(name))
        return under, over

    def quantile_resolution(self, name: str) -> float:
        """Bound on the quantile error of ``name``: one histogram bin width."""
        counts, lo, hi, _, _ = self._acc.histogram(self._k(name))
        return (hi - lo) / counts.size

    def credible_interval(self, name: str, level: float = 0.90) -> tuple[float, float]:
        a = (1 - level) / 2
        return self.quantile(name, a), self.quantile(name, 1 - a)

    # ---- output --------------------------------------------------------------------------
    def summary(self) -> list[dict[str, Any]]:
        rows = []
        for o in self.outputs:
            p5, p50, p95 = self.quantile(o, [0.05, 0.5, 0.95])
            rows.append(
                dict(
                    output=o,
                    count=self.count(o),
                    mean=self.mean(o),
                    std=self.std(o),
                    p5=p5,
                    p50=p50,
                    p95=p95,
                    min=self.min(o),
                    max=self.max(o),
                )
            )
        return rows

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: the study's identity, status counts (with the inputs that can
        make invalid_input samples), the plausibility warnings of its inputs and per-output
        statistics."""
        return dict(
            model=self.model,
            n=self.n,
            n_requested=self.n_requested,
            seed=self.seed,
            complete=self.complete,
            runner=self.runner,
            status_counts=self.status_counts,
            invalid_inputs=self.invalid_inputs,
            plausibility_warnings=[str(w) for w in self.plausibility_warnings],
            statistics=self.summary(),
        )

    def to_pandas(self):
        """The kept raw samples (``keep=K``), inputs and outputs, as a pandas DataFrame."""
        import pandas as pd

        if not self.samples:
            raise ValueError("no samples were kept: run with keep=K")
        flat = {}
        for k, v in self.samples.items():
            v = np.asarray(v)
            if v.ndim == 2:
                for j in range(v.shape[1]):
                    flat[f"{k}[{j}]"] = v[:, j]
            else:
                flat[k] = v
        return pd.DataFrame(flat)

    def __str__(self) -> str:
        head = f"crashmc Monte Carlo: model {self.model}, {self.n:,} of {self.n_requested:,} samples, seed {self.seed}" + (
            "" if self.complete else "  [INCOMPLETE: interrupted]"
        )
        counts = ", ".join(f"{k} {v:,}" for k, v in self.status_counts.items() if v)
        lines = [
            head,
            f"status: {counts}",
            f"{'output':22s} {'valid':>11s} {'mean':>12s} {'std':>11s} {'p5':>11s} {'p50':>11s} {'p95':>11s}",
        ]
        for r in self.summary():
            lines.append(
                f"{r['output']:22s} {r['count']:11,d} {r['mean']:12.5g} {r['std']:11.4g} {r['p5']:11.5g} {r['p50']:11.5g} {r['p95']:11.5g}"
            )
        lines.append("(SI units: m/s, rad, rad/s, J)")
        return "\n".join(lines)

    __repr__ = __str__
