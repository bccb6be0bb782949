"""The Rust core's layers point down: a module uses only the layers below its own.

From the bottom: ``simd``, ``kernel``, ``physics``, ``batch``, ``stats``, ``mc``, ``infer``
(``contract`` serves fuzzing and may use any). Every ``crate::<layer>`` path in a module's code
(comments and doc comments aside: rustdoc links may point anywhere) must name its own layer or
one below. Inside ``infer`` the modules are ordered too: ``evidence`` ← ``problem`` ←
(``sweep``, ``temper``, ``weighted``) ← ``smc`` ← ``state``, with ``temper`` using none of
them.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "rust" / "crashmc-core" / "src"
LAYERS = ["simd", "kernel", "physics", "batch", "stats", "mc", "infer"]
# what each infer module may use of infer (its own name aside)
INFER = {
    "evidence": set(),
    "problem": {"evidence"},
    "sweep": {"evidence", "problem"},
    "temper": set(),
    "weighted": {"evidence", "problem", "tests"},  # its tests share infer/tests.rs's problem
    "smc": {"evidence", "problem", "sweep", "temper"},
    "state": {"smc", "temper"},
    "tests": {"evidence", "problem", "sweep", "temper", "smc", "state", "weighted"},
    "mod": {"evidence", "problem", "sweep", "temper", "smc", "state", "weighted", "tests"},
}


def code_lines(path: Path):
    for n, line in enumerate(path.read_text().splitlines(), 1):
        text = line.split("//", 1)[0]
        if text.strip():
            yield n, text


def upward(path: Path, layer: str) -> list[str]:
    above = LAYERS[LAYERS.index(layer) + 1 :]
    found = []
    for n, text in code_lines(path):
        for m in re.finditer(r"crate::([a-z_]+)", text):
            if m.group(1) in above:
                found.append(f"{path.relative_to(SRC)}:{n}: {text.strip()}")
    return found


@pytest.mark.parametrize("layer", LAYERS)
def test_a_layer_uses_only_the_layers_below_it(layer):
    files = sorted((SRC / layer).rglob("*.rs"))
    assert files, f"no module in {layer}/"
    found = [hit for f in files for hit in upward(f, layer)]
    assert not found, "\n".join(found)


def test_the_reconstruction_modules_point_down():
    found = []
    for f in sorted((SRC / "infer").glob("*.rs")):
        allowed = INFER[f.stem]
        for n, text in code_lines(f):
            for m in re.finditer(r"(?:crate::infer::|super::)([a-z_]+)", text):
                used = m.group(1)
                if used in INFER and used != f.stem and used not in allowed:
                    found.append(f"infer/{f.name}:{n}: uses {used}")
    assert not found, "\n".join(found)


def test_the_checker_finds_an_upward_path(tmp_path):
    f = tmp_path / "x.rs"
    f.write_text("use crate::infer::Item; // comment\n/// [`crate::mc::Study`]\nuse crate::simd::lanes::Real;\n")
    global SRC
    old, SRC = SRC, tmp_path
    try:
        assert upward(f, "physics") == ["x.rs:1: use crate::infer::Item;"]
        assert upward(f, "infer") == []
    finally:
        SRC = old
