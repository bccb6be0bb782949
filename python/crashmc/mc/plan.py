"""From ``(model, inputs)`` to a validated study for the Rust engine.

A :class:`Plan` is a plain, picklable description of a study: which model, the distribution of
every input, the jointly sampled pairs, the profiles, the tracked outputs, seed and size. It
builds the core's typed study (``_core.McStudy`` from ``_core.Model``, ``_core.Dist``,
``_core.Pair`` and ``_core.ProfileSpec``), locally or on a Dask worker; the core maps every
sample's latent draws (the random stream's, or a uniform design's) to inputs. Everything is
checked here, or by the core naming the input, before any work starts.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from crashmc import _core, fields
from crashmc.crush import FACES
from crashmc.errors import InputError
from crashmc.mc.distributions import Correlated, Distribution, Profile, as_distribution, core_dist, dist_key, outside
from crashmc.status import Status

MODELS = ("crash3", "energy", "momentum")
PROFILE_INPUTS = ("depths1", "positions1", "depths2", "positions2")
#: Outputs a reconstruction reports (the Posterior's summary): what the weighted engine of
#: crashmc.infer follows over every proposal by default, beside the uncertain inputs and the
#: outputs the evidence reads. Names of the core's output columns (Plan.core_model().output_names).
RECONSTRUCTION_OUTPUTS = {
    "crash3": ("delta_v1", "delta_v2", "v1", "v2", "energy", "energy1", "energy2", "bes1", "bes2"),
    "energy": ("delta_v1", "delta_v2", "v1", "v2", "closing_speed_before"),
    "momentum": ("delta_v1", "delta_v2", "energy_loss", "pdof_x"),
}
#: the post-impact yaw rates, which every model gives
_YAW_AFTER = ("omega1_after", "omega2_after")
#: Outputs mc.run tracks by default: the reconstruction's, then the post-impact motion.
DEFAULT_OUTPUTS = {
    "crash3": RECONSTRUCTION_OUTPUTS["crash3"] + ("closing_speed_before", *_YAW_AFTER),
    "energy": RECONSTRUCTION_OUTPUTS["energy"] + _YAW_AFTER,
    "momentum": RECONSTRUCTION_OUTPUTS["momentum"] + ("v1x_after", "v1y_after", "v2x_after", "v2y_after", *_YAW_AFTER),
}
# inputs that may be left out, with their defaults (none changes the answer unannounced: no
# pre-impact yaw, no sideswipe, no known speed)
OPTIONAL = {
    "omega1": 0.0,
    "omega2": 0.0,
    "separation_vx": 0.0,
    "separation_vy": 0.0,
    "known_v1": math.nan,
    "known_v2": math.nan,
}
#: the energy methods' known pre-impact speed (§4), given as v1 or v2 like the scalar API
KNOWN_SPEEDS = {"v1": "known_v1", "v2": "known_v2"}
#: outputs that depend on the recovered pre-impact speeds (left out of the statistics of
#: ILL_CONDITIONED samples unless asked for)
SPEED_OUTPUTS = tuple(_core.SPEED_OUTPUTS)
#: statuses whose samples enter the statistics by default (ILL_CONDITIONED without speeds)
DEFAULT_ACCEPT = ("ok", "ill_conditioned")
RATIO_FORMS = ("mu_frac", "mu", "mu_max")


@dataclass(frozen=True)
class Plan:
    model: str
    mode: str  # the ratio form (momentum), the contact (energy), "face1/face2" (crash3)
    faces: tuple[str, ...]  # crash3: (face1, face2)
    input_names: tuple[str, ...]
    scalars: tuple  # per input: float or Distribution (0.0 for an input set by a pair)
    pairs: tuple  # ((a, b), Correlated)
    profiles: tuple  # Profile per PROFILE_INPUTS (crash3)
    outputs: tuple[str, ...]
    output_index: tuple[int, ...]
    accept: tuple[int, ...]
    accept_speeds: tuple[int, ...]
    seed: int
    n: int
    block_size: int
    bins: int

    def _description(self) -> tuple:
        """Everything that fixes the result, as plain values (hashed into the fingerprint)."""
        scal = [dist_key(v) for v in self.scalars]
        pairs = [
            (
                self.input_names.index(a),
                self.input_names.index(b),
                dist_key(p.first),
                dist_key(p.second),
                p.rho,
                p.map_kind,
                *p.map_params,
            )
            for (a, b), p in self.pairs
        ]
        profs = [
            (list(p.mean), list(p.sd), p.offset_sd, name.startswith("depths")) for name, p in zip(PROFILE_INPUTS, self.profiles)
        ]
        return (
            self.model,
            self.mode,
            scal,
            pairs,
            profs,
            list(self.output_index),
            list(self.accept),
            list(self.accept_speeds),
            self.seed,
            self.n,
            self.block_size,
            self.bins,
        )

    @cached_property
    def fingerprint(self) -> str:
        """Identifies everything that fixes the result (for checkpoints)."""
        return hashlib.sha256(repr(self._description()).encode()).hexdigest()

    def core_model(self) -> _core.Model:
        """The core's model."""
        return core_model(self.model, self.mode, self.faces)

    def core_parts(self) -> tuple:
        """The core's model, scalar inputs by name (those not in a pair), pairs and profiles:
        the typed study McStudy and InferProblem take."""
        paired = {k for key, _ in self.pairs for k in key}
        inputs = {name: core_dist(v) for name, v in zip(self.input_names, self.scalars) if name not in paired}
        pairs = [p.core(a, b) for (a, b), p in self.pairs]
        profiles = [p.core(name.startswith("depths")) for name, p in zip(PROFILE_INPUTS, self.profiles)]
        return self.core_model(), inputs, pairs, profiles

    def study(self) -> _core.McStudy:
        """The validated core study (its errors are :class:`crashmc.InputError` naming the input)."""
        model, inputs, pairs, profiles = self.core_parts()
        return _core.McStudy(
            model,
            inputs,
            pairs,
            profiles,
            outputs=list(self.outputs),
            accept=list(self.accept),
            accept_speeds=list(self.accept_speeds),
            seed=self.seed,
            n=self.n,
            block_size=self.block_size,
            bins=self.bins,
        )

    @property
    def dimensions(self) -> tuple[tuple[str, str], ...]:
        """(group, part) of each coordinate of a uniform design (quasi-Monte Carlo, Sobol'
        indices), in the core's order: the random scalar inputs in input order, each pair's two
        marginals, then each profile's offset and its points with a spread. Groups name the
        inputs as given (a pair is "A1,B1")."""
        return tuple(self.study().dimensions)


def status_codes(accept: Sequence) -> tuple[int, ...]:
    """The sorted status codes of ``accept`` (names or codes); InputError for anything else."""
    codes = []
    for a in accept:
        try:
            codes.append(int(Status[a.upper()]) if isinstance(a, str) else int(Status(a)))
        except (KeyError, ValueError):
            raise InputError("accept", f"must name statuses ({', '.join(s.name.lower() for s in Status)})", a) from None
    return tuple(sorted(set(codes)))


#: Largest study: beyond it a run would outlast any reconstruction (counters hold 2^64).
MAX_SAMPLES = 10**12

#: Samples per block by default: the unit of parallel work, of checkpoints and of the random
#: stream. 4096: block 0 is the pilot that fixes the histogram ranges and runs before the
#: parallel part, so it is kept short, and small studies split into enough blocks to keep
#: both cores busy; 10^5 samples ran at 14.9 M/s with blocks of 16384 and 19.6 M/s with 4096,
#: 10^6 and 10^7 alike (benches/README.md).
DEFAULT_BLOCK_SIZE = 4096


def make_plan(
    model: str,
    inputs: Mapping[Any, Any],
    *,
    n: int,
    seed: int,
    outputs=None,
    accept=DEFAULT_ACCEPT,
    ill_conditioned_speeds: bool = False,
    block_size: int = DEFAULT_BLOCK_SIZE,
    bins: int = 8192,
) -> Plan:
    if model not in MODELS:
        raise InputError("model", f"must be one of {', '.join(MODELS)}", model)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= MAX_SAMPLES:
        raise InputError("n", f"must be a whole number in [1, {MAX_SAMPLES:.0e}] (1e12 samples already take about a day)", n)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**64:
        raise InputError("seed", "must be a whole number in [0, 2**64)", seed)
    if isinstance(block_size, bool) or not isinstance(block_size, int) or not 1 <= block_size <= 1 << 24:
        # Blocks are the unit of parallel work, progress and checkpoints: one giant block
        # would run on one thread with nothing to show until it ends.
        raise InputError("block_size", "must be a whole number in [1, 2**24]", block_size)
    if not isinstance(bins, int) or not 16 <= bins <= 1 << 20:
        raise InputError("bins", "must be a whole number in [16, 2**20]", bins)
    inputs = dict(inputs)
    if model in ("energy", "crash3"):
        if all(k in inputs for k in KNOWN_SPEEDS):
            raise InputError(
                "v1/v2", "give at most one known pre-impact speed; the energy method finds the other", show_value=False
            )
        for alias, name in KNOWN_SPEEDS.items():
            if alias in inputs:
                inputs[name] = inputs.pop(alias)
    pairs = [(k, inputs.pop(k)) for k in list(inputs) if isinstance(k, tuple)]
    mode, faces, names = _model_inputs(model, inputs)
    allowed = (
        set(names)
        | (set(PROFILE_INPUTS) | {"face1", "face2"} if model == "crash3" else set())
        | (set(RATIO_FORMS) if model == "momentum" else set())
    )
    for key in inputs:
        if key not in allowed:
            raise InputError(
                str(key), f"is not an input of the {model} model (inputs: {', '.join(sorted(allowed))})", show_value=False
            )
    paired = set()
    checked_pairs = []
    for key, value in pairs:
        if len(key) != 2 or not all(isinstance(k, str) for k in key):
            raise InputError(str(key), "a joint input is keyed by a pair of input names", show_value=False)
        if not isinstance(value, Correlated):
            a, b = key
            raise InputError(
                str(key),
                f"must be a Correlated, BarrierLine or EnergyLine (fixed values go under their own keys, {a!r} and {b!r})",
                type(value).__name__,
            )
        for k in key:
            if k not in names:
                raise InputError(k, f"is not an input of the {model} model", show_value=False)
            if k in paired or k in inputs:
                raise InputError(k, "is given twice (alone and in a pair, or in two pairs)", show_value=False)
            paired.add(k)
        if value.map_kind != "identity" and not (key[0][:1] == "A" and key[1][:1] == "B" and key[0][1:] == key[1][1:]):
            raise InputError(str(key), "a BarrierLine or EnergyLine sets a stiffness pair such as ('A1', 'B1')", show_value=False)
        for part, marginal in zip(_marginal_fields(key, value), (value.first, value.second)):
            rule = outside_rule(part, marginal)
            if rule:
                raise InputError(f"{key[0]},{key[1]}", f"{part.path if part else ''} marginal {rule}", show_value=False)
        checked_pairs.append((key, value))
    # m2 = inf: vehicle 2 is a rigid barrier (§2), at rest; in crash3 it needs no profile or stiffness
    barrier = isinstance(inputs.get("m2"), (int, float)) and inputs["m2"] == math.inf
    if barrier and model in ("energy", "crash3"):
        if "known_v1" in inputs:
            raise InputError(
                "v1",
                "is no input against a rigid barrier (m2 = inf): the barrier is at rest and v1 follows from the crush",
                show_value=False,
            )
        if inputs.get("known_v2", 0.0) != 0.0:
            raise InputError("v2", "must be 0: a rigid barrier (m2 = inf) is at rest", inputs["known_v2"])
        inputs["known_v2"] = 0.0
    if barrier and model == "crash3":
        for k, v in (
            ("depths2", [0.0, 0.0]),
            ("positions2", [0.0, 1.0]),
            ("A2", 0.0),
            ("B2", 1.0),
            ("k2", 1.0),
            ("width2", 1.0),
            ("a2", 1.0),
            ("b2", 1.0),
        ):
            if k not in paired:
                inputs.setdefault(k, v)
    scalars: list[Distribution | float] = []
    for name in names:
        if name in paired:
            scalars.append(0.0)  # set by the pair
        elif name == "m2" and barrier:
            scalars.append(math.inf)
        elif name in inputs:
            scalars.append(as_distribution(name, inputs[name]))
            rule = support_rule(name, scalars[-1])
            if rule:
                raise InputError(KNOWN_SPEED_NAMES.get(name, name), rule, show_value=False)
        elif name in OPTIONAL:
            scalars.append(OPTIONAL[name])
        elif name == "ratio":
            form = [f for f in RATIO_FORMS if f in inputs]
            scalars.append(as_distribution(form[0], inputs[form[0]]) if form else 1.0)
            rule = support_rule(form[0], scalars[-1]) if form else None
            if rule:
                raise InputError(form[0], rule, show_value=False)
        else:
            raise InputError(name, f"is a required input of the {model} model and is missing", show_value=False)
    profiles = []
    if model == "crash3":
        for name in PROFILE_INPUTS:
            if name not in inputs:
                raise InputError(name, "is a required input of the crash3 model and is missing", show_value=False)
            v = inputs[name]
            p = v if isinstance(v, Profile) else Profile(np.asarray(v, dtype=float))
            profiles.append(p)
        for name, p in zip(PROFILE_INPUTS, profiles):
            rule = profile_order_rule(p) if name.startswith("positions") else None
            if rule:
                raise InputError(name, rule, show_value=False)
        for i in ("1", "2"):
            if len(profiles[PROFILE_INPUTS.index("depths" + i)].mean) != len(
                profiles[PROFILE_INPUTS.index("positions" + i)].mean
            ):
                raise InputError("depths" + i, "must have as many points as positions" + i, show_value=False)
    all_out = core_model(model, mode, faces).output_names
    if outputs is None:
        outputs = DEFAULT_OUTPUTS[model]
    elif outputs == "all":
        outputs = tuple(all_out)
    outputs = tuple(outputs)
    codes = status_codes(accept)
    speed_codes = codes if ill_conditioned_speeds else tuple(c for c in codes if c != Status.ILL_CONDITIONED)
    for o in outputs:
        if o not in all_out:
            raise InputError("outputs", f"{o!r} is not an output of {model} ({', '.join(all_out)})", show_value=False)
    return Plan(
        model,
        mode,
        faces,
        tuple(names),
        tuple(scalars),
        tuple(checked_pairs),
        tuple(profiles),
        outputs,
        tuple(all_out.index(o) for o in outputs),
        codes,
        speed_codes,
        int(seed),
        int(n),
        block_size,
        bins,
    )


#: Largest share of an input's distribution allowed outside the input's valid range (0.1 %):
#: beyond it the distribution is refused, since that share of the study's samples would be
#: invalid input; below it those samples are counted as invalid_input and the result names the
#: inputs responsible (MCResult.invalid_inputs).
MAX_OUTSIDE = 1e-3


def support_rule(name: str, d: Any) -> Optional[str]:
    """The rule a distribution of input ``name`` breaks when more than :data:`MAX_OUTSIDE` of it
    lies outside the input's valid range (crashmc.fields), or None."""
    return outside_rule(fields.api_field(KNOWN_SPEED_NAMES.get(name, name)), d)


def profile_order_rule(p: Profile) -> Optional[str]:
    """The rule a sampled positions profile breaks when more than :data:`MAX_OUTSIDE` of its
    draws would not increase along the face (then invalid input), or None. Each gap between
    neighbouring points is normal with variance sd_j² + sd_{j+1}² (a common offset cancels);
    the union bound over the gaps bounds the share."""
    from scipy import stats

    mean, sd = np.asarray(p.mean), np.asarray(p.sd)
    gaps, spread = np.diff(mean), np.hypot(sd[1:], sd[:-1])
    share = float(np.sum([stats.norm.cdf(-g / s) if s > 0 else float(g <= 0) for g, s in zip(gaps, spread)]))
    if share <= MAX_OUTSIDE:
        return None
    return (
        f"varies its points so much that up to {100 * min(share, 1.0):.3g} % of the draws would not increase along the face "
        f"(the smallest gap is {gaps.min():.4g} m): those samples would be invalid input; use a smaller sd or offset_sd"
    )


def _marginal_fields(key: tuple, pair: Any) -> tuple:
    """The fields of a pair's two marginals: the inputs themselves, or a stiffness line's
    coefficients (b0, b1 of a barrier line; d0, d1 of an energy line) of that vehicle."""
    if pair.map_kind == "identity":
        return tuple(fields.api_field(k) for k in key)
    names = ("b0", "b1") if pair.map_kind == "barrier" else ("d0", "d1")
    return tuple(fields.field(f"vehicle{key[0][1:]}.stiffness.{n}") for n in names)


def invalid_share(name: str, d: Any) -> float:
    """The probability that input ``name``'s distribution ``d`` draws outside the input's
    valid range (0 for inputs without one)."""
    f = fields.api_field(KNOWN_SPEED_NAMES.get(name, name))
    if f is None or f.kind is None or not isinstance(d, Distribution):
        return 0.0
    return outside(d, f.valid.lo, f.valid.hi)


def outside_rule(f: Optional[fields.Field], d: Any, written: Any = None) -> Optional[str]:
    """:func:`support_rule` for the field ``f``, its range in the unit of ``written``."""
    if f is None or f.kind is None or not isinstance(d, Distribution):
        return None
    p = outside(d, f.valid.lo, f.valid.hi)
    if p <= MAX_OUTSIDE:
        return None
    return (
        f"has {p:.3g} of its distribution outside the valid range ({f.valid.rule(f.kind, written)}): those samples "
        "would be invalid input; use a truncated distribution (truncnormal with lo/hi) or a lognormal"
    )


KNOWN_SPEED_NAMES = {v: k for k, v in KNOWN_SPEEDS.items()}


def _model_inputs(model: str, inputs: dict) -> tuple[str, tuple[str, ...], list[str]]:
    if model == "crash3":
        faces = []
        for k in ("face1", "face2"):
            if k == "face2" and k not in inputs and inputs.get("m2") == math.inf:
                inputs[k] = "front"  # a rigid barrier has no crushed face
            if k not in inputs:
                raise InputError(k, f"is a required input of the crash3 model ({', '.join(FACES)})", show_value=False)
            f = inputs[k]
            if f not in FACES:
                raise InputError(k, f"must be one of {', '.join(FACES)}", f)
            faces.append(f)
        return "/".join(faces), tuple(faces), list(_core.CRASH3_INPUTS)
    if model == "energy":
        side = "separation_vx" in inputs or "separation_vy" in inputs
        if side:  # a sideswipe's separation velocity holds the rebound: e is 0 by definition
            if "e" in inputs and not (isinstance(inputs["e"], (int, float)) and inputs["e"] == 0.0):
                raise InputError("e", "must be 0 with a separation velocity (a sideswipe: it holds the rebound)", inputs["e"])
            inputs["e"] = 0.0
        return ("sideswipe" if side else "pinned"), (), list(_core.ENERGY_INPUTS)
    forms = [f for f in RATIO_FORMS if f in inputs]
    if len(forms) > 1:
        raise InputError("mu_frac/mu/mu_max", "give at most one impulse-ratio form", show_value=False)
    return (forms[0] if forms else "mu_frac"), (), list(_core.MOMENTUM_INPUTS)


def core_model(model: str, mode: str, faces: Sequence[str] = ("front", "front")) -> _core.Model:
    """The core's model: ``mode`` is the momentum method's ratio form or the energy method's
    contact, ``faces`` crash3's crushed faces. Its ``output_names`` are the study's output
    columns (crash3's with the derived BES)."""
    if model == "crash3":
        return _core.Model.crash3(*(getattr(_core.Face, f.upper()) for f in faces))
    if model == "energy":
        return _core.Model.energy(_core.Contact.SIDESWIPE if mode == "sideswipe" else _core.Contact.PINNED)
    return _core.Model.momentum(getattr(_core.RatioMode, mode.upper()))
