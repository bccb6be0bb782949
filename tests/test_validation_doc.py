"""docs/validation.md is what `python tools/validation_report.py --out docs/` prints now: the
validation report cannot go stale behind the code it judges."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "validation.md"
SCRIPT = ROOT / "tools" / "validation_report.py"


def test_validation_report_is_regenerated_by_its_command(tmp_path):
    pytest.importorskip("matplotlib")
    out = subprocess.run(
        [sys.executable, "-W", "ignore", str(SCRIPT), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    fresh = (tmp_path / "validation.md").read_text()
    assert fresh == DOC.read_text(), "docs/validation.md is stale: run python tools/validation_report.py --out docs/"
    assert (tmp_path / "figures" / "validation" / "nhtsa_10146_barrier.png").exists()
