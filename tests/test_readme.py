"""README's Python examples run as written, in order, and say what their comments say."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import crashmc
from crashmc import units as u

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_examples_run_and_agree_with_their_comments(capsys):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) >= 4
    ns: dict = {}
    for block in blocks:
        exec(compile(block, str(README), "exec"), ns)  # noqa: S102 - the project's own README
    capsys.readouterr()
    assert ns["m"].delta_v1 / u.MPH == pytest.approx(22.860, abs=5e-4)
    assert ns["en"].v1 / u.MPH == pytest.approx(20.0, rel=1e-12) and ns["en"].v2 / u.MPH == pytest.approx(40.0, rel=1e-12)
    # the known-speed example: vehicle 2 stopped, near head-on, the other speed determined
    assert ns["r"].status == crashmc.Status.OK and ns["r"].v1 > 0
    assert ns["result"].complete and ns["result"].n == 10_000_000
    # the reconstruction: a usable posterior, much narrower than the prior
    post = ns["post"]
    lo, _, hi = post.quantile("v1", [0.05, 0.5, 0.95])
    plo, _, phi = post.prior_quantile("v1", [0.05, 0.5, 0.95])
    assert post.ok and hi - lo < 0.5 * (phi - plo)
