"""Evidence against the model's own simulated evidence (docs/reconstruction.md, "Simulated evidence").

The checks of :mod:`crashmc.infer.posterior` compare each observation with the posterior
predictive, which has already used it: latent inputs (a run-out's distance and drag, a
stiffness, a speed at the end of its prior) can absorb a contradiction that no single check
shows. This module asks instead whether the evidence as a whole is something the model
produces: it simulates evidence from the prior draw's own crashes and compares.

* Replicates: ``REPLICATES`` crashes j drawn (with replacement) from the admitted prior
  draw; each gets evidence y*_j = m(θ_j) + σ ε with every item's stated error (a run-out's
  speed and direction, an observation, crush energy; bounds stay as they are).
* The same estimator for the observed evidence and for each replicate, on the same prior
  draw (a replicate leaves its own crash out): the prior-draw log evidence
  log Ẑ = log mean_i L(y | θ_i) and the prior ESS (Σ L_i)² / Σ L_i², and their rank p-values
  (1 + replicates at or below the observed) / (REPLICATES + 1). Under the model the observed
  evidence is one more replicate, so each p-value is uniform and falls below ``TENSION_P``
  with probability TENSION_P: the threshold is the false-alarm rate.
* Bounds of the prior: an uncertain input with a bounded distribution (uniform, triangular,
  truncated normal) whose posterior median lies in the prior's outer ``PRESSED_TAIL`` on
  either end. The posterior averaged over the evidence the model produces is the prior, so
  the chance of this is at most 2 · PRESSED_TAIL per end and input (Markov).
* The item that pulls: the one whose removal raises the prior-draw log evidence most beyond
  what its removal does for the replicates (the smallest rank p-value, then the largest
  excess over the replicates' median).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from crashmc.mc.distributions import Distribution, Triangular, TruncatedNormal, Uniform

#: Simulated evidence sets (replicates) the observed evidence is ranked among.
REPLICATES = 1000
#: A statistic flags the run when its rank p-value is below this: at most 4 of the
#: REPLICATES simulated evidence sets are as far out as the observed one.
TENSION_P = 0.005
#: A bounded input's posterior median within this prior probability of either end flags it.
PRESSED_TAIL = 0.005
#: Crashes of the prior draw the test uses (its first ones): the same for the observed evidence
#: and for every replicate, so the test stays exact; fewer keep its cost (REPLICATES × TEST_ROWS
#: likelihoods) below the run's.
TEST_ROWS = 8192
#: A flagged run also names the bounded inputs whose posterior median is within this prior
#: probability of an end (the inputs the evidence pushes against their prior).
AT_BOUND_TAIL = 0.05
#: Replicates evaluated at a time (memory: CHUNK × prior draw doubles per quantity).
CHUNK = 32


@dataclass(frozen=True)
class Quantity:
    """One Gaussian term of an item: model values m_i, the observation y, the sd, and whether
    it is an angle (residuals wrapped to (-π, π])."""

    item: int
    m: np.ndarray
    y: float
    sd: np.ndarray | float
    angle: bool = False


@dataclass
class Tension:
    """The result of the simulated-evidence test (see the module docstring)."""

    replicates: int
    log_z: float  # prior-draw log evidence of the observed evidence
    log_z_sim: np.ndarray  # of each replicate
    log_ess: float
    log_ess_sim: np.ndarray
    p_log_z: float
    p_ess: float
    pressed: list = field(default_factory=list)  # (input name, "lower"/"upper", prior CDF at the posterior median)
    near: list = field(default_factory=list)  # the same within AT_BOUND_TAIL (named when the run is flagged)
    pull: Optional[str] = None  # label of the item that pulls
    pull_gain: float = math.nan  # log evidence its removal gains
    pull_gain_sim: float = math.nan  # the replicates' median gain
    items: dict = field(default_factory=dict)  # label -> (gain, replicates' median gain, p)

    @staticmethod
    def below(sim: np.ndarray, obs: float) -> int:
        """Replicates at or below the observed value."""
        return int(np.sum(sim <= obs))

    @property
    def low_evidence(self) -> bool:
        return self.p_log_z < TENSION_P

    @property
    def ess_collapse(self) -> bool:
        return self.p_ess < TENSION_P

    @property
    def flagged(self) -> bool:
        return self.low_evidence or self.ess_collapse or bool(self.pressed)

    def reasons(self) -> list:
        """One sentence per flag, naming the item that pulls."""
        out: list[str] = []
        pull = "" if self.pull is None else f"; the item that pulls: {self.pull}"
        if self.pull is not None and math.isfinite(self.pull_gain):
            pull += f" (without it the log evidence rises by {self.pull_gain:.1f}; simulated evidence: {self.pull_gain_sim:.1f})"
        if self.low_evidence:
            lo, med = float(np.min(self.log_z_sim)), float(np.median(self.log_z_sim))
            out.append(
                f"the evidence is less likely than the model's own: its prior-draw log evidence {self.log_z:.1f} is "
                f"below all but {self.below(self.log_z_sim, self.log_z)} of {self.replicates} evidence sets "
                f"simulated from the prior (p = {self.p_log_z:.3g}; lowest {lo:.1f}, median {med:.1f}){pull}"
            )
        if self.ess_collapse:
            lo = math.exp(float(np.min(self.log_ess_sim)))
            out.append(
                f"the prior ESS collapsed: {math.exp(self.log_ess):.1f}, below all but "
                f"{self.below(self.log_ess_sim, self.log_ess)} of {self.replicates} evidence sets simulated from the "
                f"prior (p = {self.p_ess:.3g}; lowest {lo:.1f}){pull}"
            )
        for name, end, u in self.pressed:
            out.append(
                f"the posterior of {name} is pressed against the {end} bound of its prior (its median is at prior "
                f"probability {u:.2g} from that end){pull}"
            )
        at = [f"{name} ({end}, {u:.2g})" for name, end, u in self.near if (name, end, u) not in self.pressed]
        if out and at:
            out.append(
                f"posteriors at a bound of their prior (the end, the prior probability beyond the median): {', '.join(at)}"
            )
        return out

    def as_dict(self) -> dict:
        def lowest(x: np.ndarray) -> list:
            return [float(np.min(x)), float(np.median(x))] if x.size else []

        return {
            "replicates": self.replicates,
            "log_evidence_prior_draw": self.log_z,
            "log_evidence_simulated": lowest(self.log_z_sim),
            "p_log_evidence": self.p_log_z,
            "prior_ess": math.exp(self.log_ess),
            "prior_ess_simulated": [math.exp(v) for v in lowest(self.log_ess_sim)],
            "p_prior_ess": self.p_ess,
            "pressed": [{"input": n, "end": e, "prior_probability": u} for n, e, u in self.pressed],
            "at_bound": [{"input": n, "end": e, "prior_probability": u} for n, e, u in self.near],
            "pulling_item": self.pull,
            "items": {k: {"gain": g, "gain_simulated": s, "p": p} for k, (g, s, p) in self.items.items()},
        }


def quantities(compiled, prior: np.ndarray, *, layout) -> tuple[list, np.ndarray]:
    """The Gaussian terms of every item on the records ``prior`` (each item's ``terms``) and
    the rows that satisfy every bounds-like item (those are kept as they are in the
    replicates)."""
    inside = np.ones(len(prior), dtype=bool)
    qs: list[Quantity] = []
    for k, (item, read) in enumerate(zip(compiled.sources, compiled.reads)):
        if item.check_kind == "inside":
            inside &= np.isfinite(prior[:, layout.item_log_likelihood(k)])
        for values, mean, sd, angle in item.terms(k, prior, layout, read):
            qs.append(Quantity(k, values, mean, sd, angle=angle))
    return qs, inside


def _wrap(x: np.ndarray) -> np.ndarray:
    return x - (2 * math.pi) * np.rint(x / (2 * math.pi))


def _lse(a: np.ndarray, axis: int = -1) -> np.ndarray:
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        return np.log(np.sum(np.exp(a - m), axis=axis)) + np.squeeze(m, axis=axis)


def bounded(d) -> Optional[tuple[float, float, Callable[[float], float]]]:
    """(lo, hi, cdf) of a distribution with a finite end, or None."""
    if isinstance(d, Uniform) and d.hi > d.lo:
        return d.lo, d.hi, lambda x: (x - d.lo) / (d.hi - d.lo)
    if isinstance(d, Triangular) and d.hi > d.lo:
        a, c, b = d.lo, d.mode, d.hi

        def tri(x: float) -> float:
            if x <= a:
                return 0.0
            if x >= b:
                return 1.0
            if x <= c:
                return (x - a) ** 2 / ((b - a) * (c - a))
            return 1.0 - (b - x) ** 2 / ((b - a) * (b - c))

        return a, b, tri
    if isinstance(d, TruncatedNormal) and d.sd > 0 and (math.isfinite(d.lo) or math.isfinite(d.hi)):
        from scipy import stats

        lo, hi = stats.norm.cdf((d.lo - d.mean) / d.sd), stats.norm.cdf((d.hi - d.mean) / d.sd)
        return d.lo, d.hi, lambda x: float((stats.norm.cdf((x - d.mean) / d.sd) - lo) / (hi - lo))
    return None


def assess(
    compiled,
    prior: np.ndarray,
    admitted: np.ndarray,
    *,
    layout,
    seed: int,
    distributions: dict,
    median: Callable[[str], float],
    labels,
) -> Optional[Tension]:
    """The simulated-evidence test of the prior draw's records ``prior`` (``admitted``: rows
    with an admitted status), and the bounds test of ``distributions`` (name -> prior
    distribution, the posterior's ``median(name)``). None when nothing is Gaussian evidence
    or the prior draw has fewer than 2 usable crashes."""
    near = []
    for name, d in distributions.items():
        b = bounded(d) if isinstance(d, Distribution) else None
        if b is None:
            continue
        x = median(name)
        if not math.isfinite(x):
            continue
        u = min(1.0, max(0.0, b[2](x)))
        if math.isfinite(b[0]) and u < AT_BOUND_TAIL:
            near.append((name, "lower", u))
        elif math.isfinite(b[1]) and 1.0 - u < AT_BOUND_TAIL:
            near.append((name, "upper", 1.0 - u))
    pressed = [p for p in near if p[2] < PRESSED_TAIL]
    qs, inside = quantities(compiled, prior, layout=layout)
    valid = admitted & inside
    for q in qs:
        valid &= np.isfinite(q.m) & np.isfinite(q.sd)
    # the test's prior draw: its first TEST_ROWS crashes (independent draws of the prior)
    n = min(len(prior), TEST_ROWS)
    valid = valid[:n]
    usable = np.flatnonzero(valid)
    if not qs or usable.size < 2:
        if not pressed:
            return None
        empty = np.empty(0)
        return Tension(0, math.nan, empty, math.nan, empty, 1.0, 1.0, pressed=pressed, near=near)
    n_items = len(compiled.items)
    mv = [q.m[:n][valid] for q in qs]
    sd = [q.sd[:n][valid] if isinstance(q.sd, np.ndarray) else q.sd for q in qs]

    def terms(ys: np.ndarray) -> np.ndarray:
        """-½ r² per quantity: (quantities, replicates, usable rows)."""
        out = np.empty((len(qs), ys.shape[1], usable.size))
        for k, q in enumerate(qs):
            r = ys[k][:, None] - mv[k][None, :]
            if q.angle:
                r = _wrap(r)
            out[k] = -0.5 * (r / sd[k]) ** 2
        return out

    item_of = np.array([q.item for q in qs])

    def stats(t: np.ndarray, drop_self: Optional[np.ndarray], without: bool) -> tuple:
        """(log Ẑ, log ESS, log Ẑ without each item when ``without``) of terms t (quantities,
        replicates, rows); ``drop_self``: each replicate's own crash, left out."""
        total = t.sum(axis=0)
        m = n - (0 if drop_self is None else 1)
        if drop_self is not None:
            total[np.arange(total.shape[0]), drop_self] = -np.inf
        top = np.max(total, axis=1, keepdims=True)
        e = np.exp(total - top)
        s1, s2 = e.sum(axis=1), (e * e).sum(axis=1)
        lz = np.log(s1) + top[:, 0] - math.log(m)
        le = 2 * np.log(s1) - np.log(s2)
        out = np.full((n_items, total.shape[0]), np.nan)
        for k in range(n_items if without else 0):
            part = total - t[item_of == k].sum(axis=0)
            if drop_self is not None:
                part[np.arange(part.shape[0]), drop_self] = -np.inf
            out[k] = _lse(part) - math.log(m)
        return lz, le, out

    rng = np.random.default_rng([int(seed) % 2**63, 0x7E51])
    pick = rng.integers(0, usable.size, REPLICATES)
    eps = rng.standard_normal((len(qs), REPLICATES))

    def evaluate(without: bool) -> tuple:
        """The statistics of the observed evidence and of every replicate."""
        obs = stats(terms(np.array([[q.y] for q in qs])), None, without)
        sim = np.empty(REPLICATES), np.empty(REPLICATES), np.empty((n_items, REPLICATES))
        for a in range(0, REPLICATES, CHUNK):
            b = min(REPLICATES, a + CHUNK)
            j = pick[a:b]
            ys = np.empty((len(qs), b - a))
            for k in range(len(qs)):
                s = sd[k][j] if isinstance(sd[k], np.ndarray) else sd[k]
                ys[k] = mv[k][j] + s * eps[k, a:b]
            sim[0][a:b], sim[1][a:b], sim[2][:, a:b] = stats(terms(ys), j, without)
        return obs, sim

    (lz0, le0, w0), (lz_sim, le_sim, w_sim) = evaluate(False)
    p_z = (1 + int(np.sum(lz_sim <= lz0[0]))) / (REPLICATES + 1)
    p_e = (1 + int(np.sum(le_sim <= le0[0]))) / (REPLICATES + 1)
    gains = {}
    best = None
    if min(p_z, p_e) < TENSION_P or pressed:  # which item pulls: only asked of a flagged run
        (_, _, w0), (_, _, w_sim) = evaluate(True)
        for k in range(n_items):
            if k not in item_of:
                continue
            g = float(w0[k, 0] - lz0[0])
            g_sim = w_sim[k] - lz_sim
            p = (1 + int(np.sum(g_sim >= g))) / (REPLICATES + 1)
            med = float(np.median(g_sim))
            gains[labels[k]] = (g, med, p)
            key = (p, -(g - med))
            if best is None or key < best[0]:
                best = (key, labels[k], g, med)
    t = Tension(
        replicates=REPLICATES,
        log_z=float(lz0[0]),
        log_z_sim=lz_sim,
        log_ess=float(le0[0]),
        log_ess_sim=le_sim,
        p_log_z=p_z,
        p_ess=p_e,
        pressed=pressed,
        near=near,
        items=gains,
    )
    if best is not None:
        t.pull, t.pull_gain, t.pull_gain_sim = best[1], best[2], best[3]
    return t
