"""The published tables (docs/model.md §11) through the public API, in US units via crashmc.units."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

import crashmc
from crashmc import units as u

from conftest import DATA, ORIGINAL, OUTPUT_MAP, SHARED, geometry_si, load_cases, published_tolerance

CASES = load_cases()


def solve_case(case: dict):
    i = case["inputs"]
    geo = geometry_si(i)
    if case["method"] == "momentum":
        return crashmc.momentum(
            **geo,
            v1=i["v1_mph"] * u.MPH,
            v2=i["v2_mph"] * u.MPH,
            omega1=i["w1_degps"] * u.DEG,
            omega2=i["w2_degps"] * u.DEG,
            theta_n=i["theta_n_deg"] * u.DEG,
            e=i["e"],
            mu_frac=i["mu_fraction_of_critical"],
        )
    return crashmc.energy(**geo, energy=i["energy_lbfft"] * u.LBF_FT, theta_e=i["theta_E_deg"] * u.DEG, e=i["e"])


@pytest.mark.parametrize("case", CASES, ids=[c["id"] for c in CASES])
def test_published_case_matches(case):
    result = solve_case(case)
    assert result.status == crashmc.Status.OK
    assert case["outputs"], "a case without outputs checks nothing"
    for key, published in case["outputs"].items():
        field, unit = OUTPUT_MAP[key]
        got = getattr(result, field) / unit
        assert abs(got - published) <= published_tolerance(published), f"{key}: got {got:.4f}, published {published}"


def test_all_four_published_tables_are_checked():
    assert {c["method"] for c in CASES} == {"momentum", "energy"}
    assert len(CASES) == 4


def _fingerprint(data: bytes) -> dict:
    return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def check_vendored(data: bytes, shared: Path) -> None:
    """``data`` is the original's bytes, by the fingerprint shipped in tests/data; where the
    original lies at ``shared``, the fingerprint is the original's."""
    recorded = json.loads(ORIGINAL.read_text())
    want = {k: recorded[k] for k in ("bytes", "sha256")}
    assert _fingerprint(data) == want, f"{DATA.name} differs from its original ({recorded['original']})"
    if shared.exists():
        assert _fingerprint(shared.read_bytes()) == want, f"{ORIGINAL.name} is not the fingerprint of {shared}"


def test_vendored_cases_equal_shared_copy():
    check_vendored(DATA.read_bytes(), SHARED)


def test_finding13_published_data_check_runs_without_shared(tmp_path):
    """Without shared/ beside the checkout the comparison still runs, and still catches a
    one-digit change of a published value."""
    absent = tmp_path / "shared" / "validation" / "published_cases.json"
    check_vendored(DATA.read_bytes(), absent)
    changed = DATA.read_text().replace('"dV1_mph": 22.86', '"dV1_mph": 22.87', 1)
    assert changed != DATA.read_text()
    with pytest.raises(AssertionError, match="differs from its original"):
        check_vendored(changed.encode(), absent)
    # and a wrong fingerprint is caught where the original is at hand
    other = tmp_path / "other.json"
    other.write_text(changed)
    with pytest.raises(AssertionError, match="is not the fingerprint"):
        check_vendored(DATA.read_bytes(), other)


def test_energy_table_is_the_momentum_table_inverted():
    """§5 on the published pair: the energy-method inputs are the momentum case's outputs."""
    for mom_id, en_id in (("table-4-1/4-2", "table-4-3/4-4"), ("table-5-1/5-2", "table-5-3/5-4")):
        mom = next(c for c in CASES if c["id"] == mom_id)
        en = next(c for c in CASES if c["id"] == en_id)
        r = solve_case(mom)
        assert abs(r.energy_loss / u.LBF_FT - en["inputs"]["energy_lbfft"]) <= published_tolerance(en["inputs"]["energy_lbfft"])
        theta_e = u.pdof_x_to_theta_e(r.pdof_x) / u.DEG
        assert abs(theta_e - en["inputs"]["theta_E_deg"]) <= published_tolerance(en["inputs"]["theta_E_deg"])
