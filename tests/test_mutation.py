"""Mutation test of the whole input surface: every quantity of every shipped case file, and
every physical argument of the impact solvers, is broken the ways a user breaks them (unit
dropped or of another dimension, 0, negative, NaN, inf, ×10⁴, left out). Each mutation must be
refused naming the field, warned about naming the field, give no result (a status that says
why), leave the answer unchanged, or be a legitimate value: valid and inside the plausibility
envelope, which the loader confirms by raising nothing. None may change the answer silently.
The counts of each outcome are printed at the end of the run and checked."""

from __future__ import annotations

import math
import re
import warnings
from collections import Counter

import numpy as np
import pytest

import crashmc
from crashmc import fields, units, workflow
from crashmc.case import CaseError, loads
from crashmc.cli.commands import _cases_dir, shipped_cases

from conftest import CRASH3_KW, PROFILE, REPORT

#: a quantity in a case file: "NUMBER UNIT" inside quotes
QUANTITY = re.compile(r'"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?) ([^"]+)"')
#: a bare number of a dimensionless field: "key = NUMBER" at the end of a line
BARE = re.compile(r"^(\s*(\w+)\s*=\s*)([-+]?\d+\.?\d*(?:[eE][-+]?\d+)?)\s*(#.*)?$")
OTHER_UNIT = {"kg": "m", "lb": "m"}  # a unit of another dimension for each; else "kg"
MUTATIONS = ("no unit", "other dimension", "zero", "negative", "nan", "inf", "x1e4")
#: mutations a correct program can never accept silently, whatever the field
NEVER_LEGITIMATE = {"no unit", "other dimension", "nan", "inf", "x1e4"}


def _sections(text: str) -> list[str]:
    """The table each line of ``text`` belongs to ("" before the first header)."""
    out, table = [], ""
    for line in text.splitlines():
        m = re.match(r"^\s*\[\s*([\w.]+)\s*\]", line)
        if m:
            table = m.group(1)
        out.append(table)
    return out


def _field(table: str, line: str) -> str:
    """The dotted field a mutation on ``line`` of ``table`` concerns, as errors name it."""
    key = re.match(r'^\s*"?([\w.]+)"?\s*=', line)
    name = key.group(1) if key else ""
    if table == "uncertainty":
        return f"uncertainty.{name}"
    return f"{table}.{name}" if table else name


def _mutants(text: str):
    """(field, mutation, mutated text) for every quantity and bare number of ``text``."""
    lines = text.splitlines()
    tables = _sections(text)
    for i, line in enumerate(lines):
        if line.lstrip().startswith("#") or tables[i] in ("", "mc") or "label" in line.split("=")[0]:
            continue
        field = _field(tables[i], line)
        for m in QUANTITY.finditer(line):
            number, unit = m.group(1), m.group(2)
            value = float(number)
            for kind in MUTATIONS:
                new = {
                    "no unit": f'"{number}"',
                    "other dimension": f'"{number} {OTHER_UNIT.get(unit, "kg")}"',
                    "zero": f'"0 {unit}"',
                    "negative": f'"{-abs(value) if value else -1.0!r} {unit}"',
                    "nan": f'"nan {unit}"',
                    "inf": f'"inf {unit}"',
                    "x1e4": f'"{value * 1e4!r} {unit}"',
                }[kind]
                mutated = line[: m.start()] + new + line[m.end() :]
                yield field, kind, "\n".join(lines[:i] + [mutated] + lines[i + 1 :])
        b = BARE.match(line)
        if b and tables[i] not in ("mc",) and b.group(2) not in ("samples", "seed"):
            value = float(b.group(3))
            for kind, new in (
                ("other dimension", f'"{value!r} m"'),
                ("zero", "0.0"),
                ("negative", repr(-abs(value) if value else -1.0)),
                ("nan", "nan"),
                ("inf", "inf"),
                ("x1e4", repr(value * 1e4)),
            ):
                mutated = f"{b.group(1)}{new}"
                yield field, kind, "\n".join(lines[:i] + [mutated] + lines[i + 1 :])


def _numbers(out) -> np.ndarray:
    """Every number a case's calculation gives (its solve, or a small study), in one array."""
    vals = []
    for r in out:
        for v in r.to_dict().values() if hasattr(r, "to_dict") else [r]:
            if isinstance(v, (float, int, np.floating, np.ndarray)):
                vals.append(np.ravel(np.asarray(v, dtype=float)))
    return np.concatenate(vals) if vals else np.zeros(0)


def _calculate(case, uncertain: bool):
    """The case's answer: its solve, and with ``uncertain`` a small study's means."""
    out = [r for k, r in workflow.solve(case).items() if k != "energy_from_momentum"]
    if uncertain:
        result = workflow.run_mc(case, samples=512, seed=3)
        out.append(np.array([result.mean(o) for o in result.outputs]))
    return out


def _evidence(case) -> list:
    """The parsed evidence as numbers (a distribution by its median and central 99.8 %)."""
    out = []
    for item in case.evidence:
        for v in item.values():
            if hasattr(v, "ppf"):
                out.append(np.array([v.ppf(0.001), v.ppf(0.5), v.ppf(0.999)]))
            elif isinstance(v, float):
                out.append(np.array([v]))
    return out


def _no_result(out) -> bool:
    statuses = [r.status for r in out if hasattr(r, "status")]
    return bool(statuses) and not any(crashmc.is_valid(s) for s in statuses)


def _classify(field: str, kind: str, text: str, baseline) -> str:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            case = loads(text, "mutant.toml")
            # evidence enters only a reconstruction: its answer is the parsed evidence itself
            out = _evidence(case) if field.startswith("evidence.") else _calculate(case, field.startswith("uncertainty."))
        except (CaseError, crashmc.InputError) as exc:
            msg = str(exc)
            return "refused" if field in msg or field.rsplit(".", 1)[0] in msg else f"refused, field not named: {msg}"
    flagged = [str(w.message) for w in caught if issubclass(w.category, crashmc.PlausibilityWarning)]
    if any(f" {field}" in m or f" {field.rsplit('.', 1)[0]}" in m for m in flagged):
        return "warned"
    if flagged:
        return f"warned, field not named: {flagged}"
    if _no_result(out):
        return "no result"
    a = _numbers(out)
    b = _numbers(_evidence(baseline) if field.startswith("evidence.") else baseline)
    if a.shape == b.shape and np.allclose(a, b, rtol=1e-12, atol=0.0, equal_nan=True):
        return "unchanged"
    return "silent" if kind in NEVER_LEGITIMATE else "legitimate"


def test_every_case_file_mutation_is_refused_flagged_or_legitimate():
    counts: Counter = Counter()
    bad = []
    for name in shipped_cases():
        text = (_cases_dir() / f"{name}.toml").read_text()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            base = loads(text, name)
            baselines = {u: _calculate(base, u) for u in (False, bool(base.uncertainty))}
        for field, kind, mutated in _mutants(text):
            baseline = (
                base if field.startswith("evidence.") else baselines[field.startswith("uncertainty.") and bool(base.uncertainty)]
            )
            outcome = _classify(field, kind, mutated, baseline)
            counts[outcome.split(",")[0]] += 1
            if outcome not in ("refused", "warned", "no result", "unchanged", "legitimate"):
                bad.append((name, field, kind, outcome))
    REPORT.append(
        f"case-file mutations: {sum(counts.values())} tried; " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
    )
    assert not bad, bad[:20]
    assert sum(counts.values()) >= 2000
    assert counts["silent"] == 0


#: physical arguments with a documented default that describes the common case, not a guess
DOCUMENTED_DEFAULTS = {"omega1", "omega2", "mu_frac", "mu", "mu_max", "v1", "v2", "separation_vx", "separation_vy"}

MOMENTUM = dict(
    m1=1500.0, m2=1400.0, k1=1.3, k2=1.3, x1=0.2, y1=1.6, x2=0.1, y2=1.5, theta=-2.4, v1=15.0, v2=10.0, theta_n=0.3, e=0.1
)
ENERGY = dict(m1=1500.0, m2=1400.0, k1=1.3, k2=1.3, x1=0.2, y1=1.6, x2=0.1, y2=1.5, theta=-2.4, energy=1e5, theta_e=0.3, e=0.1)


def _api_calls():
    yield "momentum", lambda kw: crashmc.momentum(**kw), MOMENTUM
    yield "energy", lambda kw: crashmc.energy(**kw), ENERGY
    yield (
        "crash3",
        lambda kw: crashmc.crash3(**kw),
        dict(CRASH3_KW, depths1=PROFILE[0], positions1=PROFILE[1], depths2=PROFILE[0], positions2=PROFILE[1]),
    )


def test_every_api_argument_mutation_is_refused_flagged_or_legitimate():
    pint = pytest.importorskip("pint")
    q = pint.UnitRegistry().Quantity
    counts: Counter = Counter()
    bad = []
    for fn, call, base in _api_calls():
        reference = call(base)
        for arg, value in base.items():
            f = fields.api_field(arg)
            if f is None or f.kind is None or isinstance(value, list):
                continue
            si = units.KINDS[f.kind][0]
            trials = {
                "omitted": None,
                "other dimension": q(value, "kg" if f.kind != "mass" else "m"),
                "no unit": q(value, "") if f.kind in units.ANGULAR else None,
                "zero": 0.0,
                "negative": -abs(value) if value else -1.0,
                "nan": math.nan,
                "inf": math.inf,
                "x1e4": value * 1e4,
                "in its unit": q(value, si) if si else None,
            }
            for kind, new in trials.items():
                if new is None and kind != "omitted":
                    continue
                kw = {k: v for k, v in base.items() if k != arg} if kind == "omitted" else dict(base, **{arg: new})
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    try:
                        r = call(kw)
                    except (TypeError, crashmc.InputError) as exc:
                        outcome = "refused" if re.search(rf"\b{arg}\b", str(exc)) else f"refused, not named: {exc}"
                        if kind == "omitted" and fn not in f.required and arg not in ("theta",):
                            outcome = f"refused, but the field table does not require it for {fn}"
                    else:
                        flagged = [str(w.message) for w in caught if issubclass(w.category, crashmc.PlausibilityWarning)]
                        if any(m.startswith(f"{arg} = ") for m in flagged):
                            outcome = "warned"
                        elif not crashmc.is_valid(r.status):
                            outcome = "no result"
                        elif np.allclose(_numbers([r]), _numbers([reference]), rtol=1e-12, equal_nan=True):
                            outcome = "unchanged"
                        elif kind == "omitted" and fn in f.required:
                            outcome = "silent"  # the field table says the model requires it
                        elif kind == "omitted" and arg in DOCUMENTED_DEFAULTS:
                            outcome = "documented default"
                        elif arg == "m2" and kind == "inf":
                            outcome = "documented barrier"
                        else:
                            outcome = "silent" if kind in NEVER_LEGITIMATE | {"omitted", "in its unit"} else "legitimate"
                counts[outcome.split(",")[0]] += 1
                if outcome not in (
                    "refused",
                    "warned",
                    "no result",
                    "unchanged",
                    "legitimate",
                    "documented default",
                    "documented barrier",
                ):
                    bad.append((fn, arg, kind, outcome))
    REPORT.append(f"API mutations: {sum(counts.values())} tried; " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    assert not bad, bad[:20]
    assert counts["silent"] == 0


def test_mutation_counts_include_every_shipped_case():
    names = shipped_cases()
    assert len(names) >= 10
    assert all(any(True for _ in _mutants((_cases_dir() / f"{n}.toml").read_text())) for n in names)


def test_a_known_slip_is_caught_by_the_mutation_classifier():
    """The classifier itself can fail: a value outside the envelope that nothing flags."""
    text = (_cases_dir() / "published_4_1.toml").read_text()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        base = _calculate(loads(text), False)
    changed = text.replace('v = "20 mph"', 'v = "21 mph"', 1)
    assert changed != text
    assert _classify("vehicle1.v", "x1e4", changed, base) == "silent"
    assert _classify("vehicle1.v", "zero", changed, base) == "legitimate"
