"""Evidence items of a reconstruction (docs/model.md §13), checked before any work.

Every item is a likelihood factor of a sample's outputs (and, for run-out and crush energy,
of latent inputs of its own, with priors like any study input). SI units: m, m/s, rad, J.
"""

from __future__ import annotations

import difflib
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any, Optional, Union

from crashmc import _core
from crashmc.crush import FACES
from crashmc.errors import InputError
from crashmc.mc.distributions import (
    Correlated,
    Distribution,
    Profile,
    as_distribution,
    outside,
)
from crashmc.mc.plan import MAX_OUTSIDE, core_model

Value = Union[float, Distribution]


def known_names(model: str) -> list:
    """The outputs and inputs of ``model`` that evidence may name (Observe, Bounds, a case
    file's ``[evidence]`` keys)."""
    # the output and input names do not depend on the ratio form, contact or faces
    m = core_model(model, {"momentum": "mu_frac", "energy": "pinned"}.get(model, ""))
    return list(m.output_names) + list(m.input_names)


def unknown_name_rule(name: str, model: str, known) -> str:
    """The rule for an evidence name that is no output or input of ``model``, with the closest
    known names (difflib)."""
    known = list(known)
    lower = {k.lower(): k for k in known}
    close = difflib.get_close_matches(str(name).lower(), list(lower), n=3, cutoff=0.6)
    close = [lower[c] for c in close]
    hint = f"; did you mean {' or '.join(close)}?" if close else f" (outputs and inputs: {', '.join(known)})"
    return f"is an unknown output: {name!r} is not an output or input of the {model} model{hint}"


def check_name(model: str, name: str, field: str) -> None:
    """InputError naming ``field`` (as the user wrote it, e.g. ``evidence.deltav1``) when
    ``name`` is no output or input of ``model``: for a case loader, before it reads the
    value's units from the name."""
    known = known_names(model)
    if name not in known:
        raise InputError(field, unknown_name_rule(name, model, known), show_value=False)


def _positive_input(item: str, name: str, v, unit: str, *, zero: bool = False) -> None:
    """A run-out distance or drag factor: a number > 0 (>= 0 with ``zero``), or a distribution
    with a positive mean and at most MAX_NONPOSITIVE of its probability at or below 0."""
    if not isinstance(v, Distribution):
        f = _finite(item, name, v)
        if not (f >= 0 if zero else f > 0):
            raise InputError(f"{item}.{name}", f"must be {'>=' if zero else '>'} 0{unit}", v)
        return
    # as for a study's inputs (mc.plan.MAX_OUTSIDE): draws at or below 0 have no run-out speed
    # or crush energy and weigh 0, which would truncate the prior unannounced
    mean, share = v.mean_value(), outside(v, 0.0, math.inf)
    if not mean > 0 or share > MAX_OUTSIDE:
        raise InputError(
            f"{item}.{name}",
            f"must lie in (0, inf): its distribution has mean {mean:.4g}{unit} and {100 * share:.3g} % of its probability "
            f"at or below 0 (at most {100 * MAX_OUTSIDE:g} % allowed, and a positive mean); use a truncated normal "
            "(lo = 0) or a lognormal",
            v,
        )


def _finite(item: str, name: str, v, *, positive: bool = False) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise InputError(f"{item}.{name}", "must be a number", v) from None
    if not math.isfinite(f):
        raise InputError(f"{item}.{name}", "must be finite", v)
    if positive and not f > 0:
        raise InputError(f"{item}.{name}", "must be > 0", v)
    return f


@dataclass(frozen=True)
class Observe:
    """An observed output (or input) with a Gaussian error: L = exp(-½((y - value)/sd)²).

    E.g. an event data recorder's ΔV: ``Observe("delta_v1", 7.2, 0.36)``."""

    output: str
    value: float
    sd: float
    label: Optional[str] = None

    #: the item's check is a predictive CDF value (Φ of a residual)
    check_kind = "cdf"

    def default_label(self) -> str:
        return f"observe {self.output}"

    def terms(self, k: int, rows, layout, read: int) -> list:
        """The item's Gaussian terms on records ``rows``: (values, mean, sd, is_angle)."""
        return [(rows[:, read], float(self.value), float(self.sd), False)]


@dataclass(frozen=True)
class Bounds:
    """Bounds on an output (or input): L = 1 inside [lo, hi], 0 outside."""

    output: str
    lo: float
    hi: float
    label: Optional[str] = None

    #: the item's check is the prior's share inside the bounds
    check_kind = "inside"

    def default_label(self) -> str:
        return f"bounds {self.output}"

    def terms(self, k: int, rows, layout, read: int) -> list:
        """No Gaussian term: the bounds hold as they are in the replicates."""
        return []


@dataclass(frozen=True)
class RunOut:
    """Run-out to rest of vehicle ``vehicle`` (1 or 2): post-impact speed s = sqrt(2 f g d) with
    the distance ``distance`` d (m) and drag factor ``drag`` f, each a float or a
    distribution (latent inputs of their own); the direction of travel ``direction`` φ (rad,
    CCW from vehicle 1's heading, like theta; None: speed only). The factor compares the
    model's post-impact velocity (v{i}x_after, v{i}y_after) with s (-sin φ, cos φ):
    Gaussian errors ``speed_sd`` (m/s, required: the run-out model's error has no default) on
    the speed and ``direction_sd`` (rad) on φ."""

    vehicle: int
    distance: Value
    direction: Optional[float] = None
    drag: Optional[Value] = None
    speed_sd: Optional[float] = None
    direction_sd: Optional[float] = None
    label: Optional[str] = None

    check_kind = "cdf"

    def default_label(self) -> str:
        return f"runout{self.vehicle}"

    def terms(self, k: int, rows, layout, read: int) -> list:
        """The speed residual against 0 and, with a direction, the model direction."""
        speed, model_speed, model_dir = (rows[:, layout.item_derived(k, j)] for j in range(3))
        # compile_evidence has checked speed_sd and, with a direction, direction_sd
        out = [(model_speed - speed, 0.0, float(self.speed_sd or 0.0), False)]
        if self.direction is not None:
            out.append((model_dir, float(self.direction), float(self.direction_sd or 0.0), True))
        return out


@dataclass(frozen=True)
class CrushEnergy:
    """For the momentum model: its energy loss against the crush energy of two measured
    profiles (§6), E = Σ E_0,i (1 + tan² α_i) with the sample's own force direction
    θ_E = PDOF_x + 90°, and a Gaussian relative model error ``rel_sd``.

    ``depths1`` … ``positions2`` are lists or :class:`crashmc.mc.Profile` (uncertain as in a
    crash3 study); ``stiffness`` maps "A1", "B1", "A2", "B2" to values or distributions, or
    pairs such as ("A1", "B1") to a :class:`crashmc.mc.BarrierLine` / ``EnergyLine`` /
    ``Correlated`` (§7)."""

    depths1: Any
    positions1: Any
    depths2: Any
    positions2: Any
    stiffness: Mapping[Any, Any]
    face1: str = "front"
    face2: str = "front"
    rel_sd: float = 0.1
    label: Optional[str] = None

    check_kind = "cdf"

    def default_label(self) -> str:
        return "crush_energy"

    def terms(self, k: int, rows, layout, read: int) -> list:
        """(energy loss - crush energy) / crush energy against 0 with sd rel_sd."""
        import numpy as np

        energy = rows[:, layout.item_derived(k, 0)]
        with np.errstate(divide="ignore", invalid="ignore"):
            return [((rows[:, read] - energy) / energy, 0.0, float(self.rel_sd), False)]


Item = Union[Observe, Bounds, RunOut, CrushEnergy]
#: the kinds of evidence: crashmc.infer exports each of them (``__all__``)
KINDS = (Observe, Bounds, RunOut, CrushEnergy)
__all__ = ["Observe", "Bounds", "RunOut", "CrushEnergy"]


def default_label(item, k: int) -> str:
    """The item's own label, else its kind's (``default_label`` of each dataclass)."""
    return item.label or item.default_label()


@dataclass
class Compiled:
    """Evidence as the core takes it: the evidence inputs (names, distributions, pairs,
    profiles) and one descriptor per item."""

    aux_names: list = field(default_factory=list)
    aux_scalars: list = field(default_factory=list)  # Distribution or float per aux name
    aux_pairs: list = field(default_factory=list)  # ((a, b), Correlated)
    aux_profile_names: list = field(default_factory=list)
    aux_profiles: list = field(default_factory=list)  # (Profile, clip_zero)
    #: the core's items (crashmc._core.Evidence), built directly from the dataclasses
    items: list = field(default_factory=list)
    #: the user's items, one per core item (what the checks and the tension test ask)
    sources: list = field(default_factory=list)
    #: per item, the record column its terms read (an observed input or output, a crush
    #: item's energy loss; -1 for none)
    reads: list = field(default_factory=list)
    labels: list = field(default_factory=list)
    derived: list = field(default_factory=list)  # per item: names of its derived values (up to 3)
    checks: list = field(default_factory=list)  # per item: names of its check quantities (up to 2)
    #: what compiled it: (model, input names, output names, evidence)
    args: tuple = ()

    def __reduce__(self):
        # the core's items are not picklable; the evidence compiles to the same items again
        return (compile_evidence, self.args)


def _kind_names() -> str:
    names = [f"infer.{k.__name__}" for k in KINDS]
    return ", ".join(names[:-1]) + " or " + names[-1]


def evidence_list(evidence) -> list:
    """The items of ``evidence`` (one item or an iterable of them) as a list; InputError for
    anything else or for no item."""
    if isinstance(evidence, KINDS):
        return [evidence]
    try:
        items = list(evidence)
    except TypeError:
        raise InputError("evidence", f"must be a list of {_kind_names()} items", evidence) from None
    if not items:
        raise InputError("evidence", "needs at least one item", show_value=False)
    return items


def _normalized(item):
    """``item`` with its top-level plain numbers as floats: what compiles to the same core
    items, so that the problem's digest (a checkpoint's fingerprint) does not depend on
    writing ``value=7`` or ``value=7.0``. Only crashmc's own kinds are rewritten."""
    if type(item) not in KINDS:
        return item
    changes = {
        f.name: float(v)
        for f in fields(item)
        if isinstance(v := getattr(item, f.name), numbers.Real) and not isinstance(v, bool) and f.name not in ("vehicle", "label")
    }
    return replace(item, **changes) if changes else item


def compile_evidence(model: str, input_names, output_names, evidence) -> Compiled:
    """Checks every item (InputError naming ``evidence[k]`` and the rule) and lays out the
    evidence inputs."""
    evidence = evidence_list(evidence)
    input_names, output_names = list(input_names), list(output_names)
    c = Compiled(args=(model, input_names, output_names, [_normalized(e) for e in evidence]))
    labels = set()
    # inputs and outputs come first in a record, so their columns do not depend on the rest
    base = _core.RecordLayout(len(input_names), len(output_names), 0, 0)

    def column(item_name: str, name):
        """The core's column of an output or input, and its record column."""
        if name in output_names:
            k = output_names.index(name)
            return _core.Column.output(k), base.output(k)
        if name in input_names:
            k = input_names.index(name)
            return _core.Column.input(k), base.input(k)
        raise InputError(f"{item_name}.output", unknown_name_rule(name, model, output_names + input_names), show_value=False)

    def aux(item_name: str, name: str, v) -> int:
        try:
            d = as_distribution(name, v)
        except InputError as exc:
            raise InputError(f"{item_name}.{name.split('.')[-1]}", exc.rule, v) from None
        c.aux_names.append(name)
        c.aux_scalars.append(d)
        return len(c.aux_names) - 1

    for k, item in enumerate(evidence):
        name = f"evidence[{k}]"
        if not isinstance(item, KINDS):
            raise InputError(name, f"must be an {_kind_names()}", type(item).__name__)
        label = default_label(item, k)
        if label in labels:
            label = f"{label} ({k})"
        labels.add(label)
        c.labels.append(label)
        c.sources.append(item)
        name = f"evidence[{k}] ({label})"
        if isinstance(item, Observe):
            col, read = column(name, item.output)
            value = _finite(name, "value", item.value)
            sd = _finite(name, "sd", item.sd)
            if not sd > 0:
                raise InputError(f"{name}.sd", "must be > 0 (a Gaussian error needs a positive sd)", item.sd)
            c.items.append(_core.Evidence.observe(col, value, sd))
            c.reads.append(read)
            c.derived.append([])
            c.checks.append([item.output])
        elif isinstance(item, Bounds):
            col, read = column(name, item.output)
            lo, hi = _finite(name, "lo", item.lo), _finite(name, "hi", item.hi)
            if not lo < hi:
                raise InputError(f"{name}.lo", f"must be below hi ({hi})", lo)
            c.items.append(_core.Evidence.bounds(col, lo, hi))
            c.reads.append(read)
            c.derived.append([])
            c.checks.append([item.output])
        elif isinstance(item, RunOut):
            if item.vehicle not in (1, 2) or isinstance(item.vehicle, bool):
                raise InputError(f"{name}.vehicle", "must be 1 or 2", item.vehicle)
            i = item.vehicle
            vx, vy = f"v{i}x_after", f"v{i}y_after"
            if vx not in output_names:
                raise InputError(name, f"the {model} model has no post-impact velocity output {vx}", show_value=False)
            if item.drag is None:
                raise InputError(f"{name}.drag", "a run-out distance needs a drag factor (s = sqrt(2 f g d))", show_value=False)
            for what, v in (("distance", item.distance), ("drag", item.drag)):
                if isinstance(v, str):
                    raise InputError(
                        f"{name}.{what}", "must be a number (SI) or a distribution; strings with units belong in case files", v
                    )
            _positive_input(name, "distance", item.distance, " m", zero=True)
            _positive_input(name, "drag", item.drag, "")
            if item.direction is None:
                direction, dsd = math.nan, 1.0
            else:
                direction = _finite(name, "direction", item.direction)
                if item.direction_sd is None:
                    raise InputError(f"{name}.direction_sd", "a direction of travel needs its sd", show_value=False)
                dsd = _finite(name, "direction_sd", item.direction_sd)
                if not dsd > 0:
                    raise InputError(f"{name}.direction_sd", "must be > 0 rad", item.direction_sd)
                if abs(direction) > 2 * math.pi + 1e-9:
                    raise InputError(
                        f"{name}.direction", "must lie within one turn either way (|direction| <= 2π rad)", direction
                    )
            if item.speed_sd is None:
                raise InputError(
                    f"{name}.speed_sd",
                    "is required: the model error of the run-out speed (m/s), e.g. 0.5; it has no default",
                    show_value=False,
                )
            speed_sd = _finite(name, "speed_sd", item.speed_sd)
            if not speed_sd > 0:
                raise InputError(f"{name}.speed_sd", "must be > 0 m/s", item.speed_sd)
            tag = f"runout{i}" if label == f"runout{i}" else label.replace(" ", "_")
            kd = aux(name, f"{tag}.distance", item.distance)
            kf = aux(name, f"{tag}.drag", item.drag)
            c.items.append(
                _core.Evidence.runout(
                    output_names.index(vx),
                    output_names.index(vy),
                    kd,
                    kf,
                    direction=direction,
                    direction_sd=dsd,
                    speed_sd=speed_sd,
                )
            )
            c.reads.append(-1)
            c.derived.append([f"{tag}.speed", f"{tag}.model_speed", f"{tag}.model_direction"])
            c.checks.append([f"{tag} speed"] + ([f"{tag} direction"] if item.direction is not None else []))
        else:  # CrushEnergy
            if model != "momentum":
                raise InputError(
                    name,
                    "crush energy is evidence for the momentum model (crash3 already solves from the profiles)",
                    show_value=False,
                )
            rel = _finite(name, "rel_sd", item.rel_sd)
            if not rel > 0:
                raise InputError(f"{name}.rel_sd", "must be > 0", item.rel_sd)
            faces = []
            for f in (item.face1, item.face2):
                if f not in FACES:
                    raise InputError(f"{name}.face", f"must be one of {', '.join(FACES)}", f)
                faces.append(f)
            prof_idx = []
            for pname in ("depths1", "positions1", "depths2", "positions2"):
                v = getattr(item, pname)
                try:
                    p = v if isinstance(v, Profile) else Profile([float(x) for x in v])
                except (TypeError, ValueError, InputError) as exc:
                    raise InputError(
                        f"{name}.{pname}", f"must be a list of numbers or a Profile ({exc})", show_value=False
                    ) from None
                if len(p.mean) < 2:
                    raise InputError(f"{name}.{pname}", "needs at least 2 points", show_value=False)
                c.aux_profile_names.append(f"crush.{pname}")
                c.aux_profiles.append((p, pname.startswith("depths")))
                prof_idx.append(len(c.aux_profiles) - 1)
            for side in ("1", "2"):
                if len(c.aux_profiles[prof_idx[0 if side == "1" else 2]][0].mean) != len(
                    c.aux_profiles[prof_idx[1 if side == "1" else 3]][0].mean
                ):
                    raise InputError(f"{name}.depths{side}", f"must have as many points as positions{side}", show_value=False)
            stiff = dict(item.stiffness)
            ab = {}
            for key, v in stiff.items():
                if isinstance(key, tuple):
                    if len(key) != 2 or not all(x in ("A1", "B1", "A2", "B2") for x in key) or not isinstance(v, Correlated):
                        raise InputError(
                            f"{name}.stiffness",
                            "a pair is keyed like ('A1', 'B1') and is a Correlated, BarrierLine or EnergyLine",
                            str(key),
                        )
                    a_idx = aux(name, f"crush.{key[0]}", 0.0)
                    b_idx = aux(name, f"crush.{key[1]}", 0.0)
                    c.aux_pairs.append(((f"crush.{key[0]}", f"crush.{key[1]}"), v))
                    ab[key[0]], ab[key[1]] = a_idx, b_idx
                elif key in ("A1", "B1", "A2", "B2"):
                    if isinstance(v, str):
                        raise InputError(f"{name}.stiffness.{key}", "must be a number (SI) or a distribution", v)
                    unit = " N/m" if key[0] == "A" else " N/m²"
                    _positive_input(name, f"stiffness.{key}", v, unit, zero=key[0] == "A")
                    ab[key] = aux(name, f"crush.{key}", v)
                else:
                    raise InputError(f"{name}.stiffness", "keys are A1, B1, A2, B2 or pairs of them", str(key))
            missing = [s for s in ("A1", "B1", "A2", "B2") if s not in ab]
            if missing:
                raise InputError(f"{name}.stiffness", f"is missing {', '.join(missing)}", show_value=False)
            c.items.append(
                _core.Evidence.crush_energy(
                    output_names.index("energy_loss"),
                    output_names.index("pdof_x"),
                    input_names.index("theta"),
                    faces=tuple(getattr(_core.Face, f.upper()) for f in faces),
                    a=[ab["A1"], ab["A2"]],
                    b=[ab["B1"], ab["B2"]],
                    profiles=prof_idx,
                    rel_sd=rel,
                )
            )
            c.reads.append(base.output(output_names.index("energy_loss")))
            c.derived.append(["crush_energy", "crush_energy1", "crush_energy2"])
            c.checks.append(["energy_loss vs crush"])
    return c
