"""The ``[evidence]`` tables of case files: reconstruction evidence (docs/model.md §13,
crashmc.infer) parsed and checked against crashmc.fields, in the user's units.

Built on :mod:`crashmc.case_base`; :func:`crashmc.case.loads` calls :func:`evidence`."""

from __future__ import annotations

import math
import re
from typing import Any

from crashmc import fields as ft
from crashmc.case_base import Case, CaseError, _distribution, _line_of, parse_quantity, valid_rule
from crashmc.fields import suggest

#: the unit kind of an observable name (crashmc.fields.observable_kind)
_evidence_kind = ft.observable_kind


def observable_names() -> set[str]:
    """Every name an [evidence] observation or bounds may name: any model's outputs and inputs
    (the model is chosen later, from the whole case)."""
    from crashmc.infer.evidence import known_names

    return {n for model in ("crash3", "energy", "momentum") for n in known_names(model)}


#: the run-out fields and their unit kinds (crashmc.fields)
RUNOUT = {f.path.rsplit(".", 1)[1]: f.kind for f in ft.FIELDS if f.path.startswith("evidence.runout{i}.")}


def _value(case: Case, path: str, value: Any, kind: Any) -> float:
    """An evidence quantity in SI, held to its valid range, its text kept in case.written."""
    si = parse_quantity(value, kind, path)
    rule = valid_rule(path, si, value)
    if rule:
        raise ValueError(rule)
    case.written[path] = value
    return si


def evidence(case: Case, raw: Any) -> list:
    """``[evidence]``: ``"<output>" = { value = "...", sd = "..." }`` (an observation) or
    ``{ lo = "...", hi = "..." }`` (bounds), with the output's units; ``[evidence.runout1]`` /
    ``[evidence.runout2]`` with ``distance`` (a quantity or a distribution), ``drag`` (a number
    or a distribution), ``direction``, ``direction_sd``, ``speed_sd``; ``[evidence.crush_energy]``
    with ``rel_sd`` (the momentum model's energy loss against both vehicles' crush and
    stiffness, with their [uncertainty]). Returns plain dicts in SI
    (distributions as crashmc.mc distributions)."""
    src, text = case.source, case.text
    if not isinstance(raw, dict):
        raise CaseError(src, "evidence", "must be a table", _line_of(text, "evidence"))
    items = []
    for key, spec in raw.items():
        path = f"evidence.{key}"
        line = _line_of(text, path) or _line_of(text, "evidence")
        if isinstance(spec, dict) and "label" in spec and not isinstance(spec["label"], str):
            raise CaseError(src, f"{path}.label", f"must be text (a quoted string), got {spec['label']!r}", line)
        if key == "crush_energy":
            if not isinstance(spec, dict):
                raise CaseError(src, path, "must be a table { rel_sd = ..., label = ... }", line)
            for k in spec:
                if k not in ("rel_sd", "label"):
                    raise CaseError(
                        src, f"{path}.{k}", "is not a crush-energy field (fields: rel_sd, label)", _line_of(text, f"{path}.{k}")
                    )
            if "rel_sd" not in spec:
                raise CaseError(
                    src, f"{path}.rel_sd", "is required: the relative model error of the crush energy (e.g. 0.10)", line
                )
            rel = spec["rel_sd"]
            if isinstance(rel, bool) or not isinstance(rel, (int, float)) or not 0 < rel < 10:
                raise CaseError(
                    src, f"{path}.rel_sd", "must be a number in (0, 10) (dimensionless)", _line_of(text, f"{path}.rel_sd")
                )
            for i in (1, 2):
                v = case.vehicles[i - 1] if len(case.vehicles) >= i else None
                if v is None or v.barrier or v.crush is None or not v.stiffness:
                    raise CaseError(src, path, f"crush-energy evidence needs vehicle{i}.crush and vehicle{i}.stiffness", line)
            items.append({"kind": "crush_energy", "rel_sd": float(rel), "label": spec.get("label", "crush energy")})
            continue
        m = re.fullmatch(r"runout([12])", key)
        if m:
            if not isinstance(spec, dict):
                raise CaseError(src, path, "must be a table of distance, drag, direction, direction_sd, speed_sd", line)
            for k in spec:
                if k not in RUNOUT:
                    raise CaseError(src, f"{path}.{k}", f"is not a run-out field (fields: {', '.join(RUNOUT)})", line)
            if "distance" not in spec:
                raise CaseError(src, f"{path}.distance", "is required", line)
            if "drag" not in spec:
                raise CaseError(src, f"{path}.drag", "a run-out distance needs a drag factor (s = sqrt(2 f g d))", line)
            if "speed_sd" not in spec:
                rule = 'is required: the model error of the run-out speed, e.g. speed_sd = "0.5 m/s" (it has no default)'
                raise CaseError(src, f"{path}.speed_sd", rule, line)
            item = {"kind": "runout", "vehicle": int(m.group(1)), "label": f"runout{m.group(1)}"}
            for k, kind in RUNOUT.items():
                if k not in spec:
                    continue
                v = spec[k]
                try:
                    item[k] = (
                        _distribution(
                            case, f"{path}.{k}", v, kind, error=lambda p, rule: CaseError(src, p, rule, _line_of(text, p))
                        )
                        if isinstance(v, dict)
                        else _value(case, f"{path}.{k}", v, kind)
                    )
                except CaseError:
                    raise
                except ValueError as exc:
                    raise CaseError(src, f"{path}.{k}", str(exc), _line_of(text, f"{path}.{k}")) from None
            items.append(item)
            continue
        if not isinstance(spec, dict):
            raise CaseError(src, path, "must be { value = ..., sd = ... } or { lo = ..., hi = ... }", line)
        known = observable_names()
        if key not in known:
            rule = f"is not an output or input of any model{suggest(key, known)} (or runout1, runout2, crush_energy)"
            raise CaseError(src, path, rule, line)
        kind = _evidence_kind(key)
        keys = set(spec) - {"label"}

        def quantity(part: str) -> float:
            si = parse_quantity(spec[part], kind, f"{path}.{part}")
            ok = (si > 0 if part == "sd" else True) and (math.isfinite(si) or part in ("lo", "hi") and not math.isnan(si))
            if not ok:
                rule = "must be finite and > 0" if part == "sd" else "must be a number" if part != "value" else "must be finite"
                raise ValueError(f"{part} {rule}, got {spec[part]!r}")
            case.written[f"{path}.{part}"] = spec[part]
            return si

        try:
            if keys == {"value", "sd"}:
                items.append(
                    {
                        "kind": "observe",
                        "output": key,
                        "value": quantity("value"),
                        "sd": quantity("sd"),
                        "label": spec.get("label"),
                    }
                )
            elif keys == {"lo", "hi"}:
                items.append(
                    {
                        "kind": "bounds",
                        "output": key,
                        "lo": quantity("lo"),
                        "hi": quantity("hi"),
                        "label": spec.get("label"),
                    }
                )
                if not items[-1]["lo"] < items[-1]["hi"]:
                    raise ValueError(f"lo = {spec['lo']!r} must be below hi = {spec['hi']!r}")
            else:
                raise ValueError("must have value and sd (an observation) or lo and hi (bounds)")
        except ValueError as exc:
            raise CaseError(src, path, str(exc), line) from None
    return items
