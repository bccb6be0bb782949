"""The Rust core's layers point down: a module uses only the layers below its own.

From the bottom: ``simd``, ``kernel``, ``physics``, ``batch``, ``stats``, ``mc``, ``infer``
(``contract`` serves fuzzing and may use any). Every path from the crate root in a module's
code (``crate::x``, ``super::super::x``, groups ``crate::{x, y::z}`` expanded, re-exports at
the root resolved: ``crate::Status`` is the kernel's) must name its own layer or one below;
comments, doc comments and strings aside (rustdoc links may point anywhere). Inside ``infer``
the modules are ordered too: ``evidence`` ← ``problem`` ← (``sweep``, ``weighted``) ← ``smc``
← ``state``, ``proposal`` below ``weighted`` and ``smc``, and ``temper`` and ``proposal`` use
none of them; a name ``infer/mod.rs`` re-exports counts as a
use of the module it comes from (an inline ``mod tests``'s ``super`` is its own file).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "rust" / "crashmc-core" / "src"
LAYERS = ["simd", "kernel", "physics", "batch", "stats", "mc", "infer"]
# names the crate root re-exports, and the layer they come from (lib.rs)
ROOT_NAMES = {"Status": "kernel", "Invalid": "kernel"}
# what each infer module may use of infer (its own name aside)
INFER = {
    "evidence": set(),
    "problem": {"evidence"},
    "sweep": {"evidence", "problem"},
    "temper": set(),
    "proposal": set(),
    "weighted": {"evidence", "problem", "proposal", "tests"},  # its tests share infer/tests.rs's problem
    "smc": {"evidence", "problem", "sweep", "temper", "proposal"},
    "state": {"smc", "temper"},
    "tests": {"evidence", "problem", "sweep", "temper", "proposal", "smc", "state", "weighted", "*"},
    "mod": {"evidence", "problem", "sweep", "temper", "proposal", "smc", "state", "weighted", "tests"},
}
_STRING = re.compile(r'"(?:\\.|[^"\\])*"')
_COMMENT = re.compile(r"//[^\n]*")
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*|\*")


def code(text: str) -> str:
    """``text`` with its strings emptied and its comments removed (newlines kept)."""
    return _COMMENT.sub("", _STRING.sub('""', text))


def _heads(rest: str) -> list[str]:
    """The first segment of each path at the start of ``rest`` (a group gives several)."""
    rest = rest.lstrip()
    if not rest.startswith("{"):
        m = _IDENT.match(rest)
        return [m.group(0)] if m else []
    depth, items, cur = 0, [], ""
    for ch in rest[1:]:
        if ch == "{":
            depth += 1
        elif ch == "}":
            if depth == 0:
                break
            depth -= 1
        if ch == "," and depth == 0:
            items.append(cur)
            cur = ""
        else:
            cur += ch
    items.append(cur)
    return [h for item in items for h in _heads(item) if h != "self"]


def uses(text: str, prefix: str) -> list[tuple[int, str]]:
    """(line, first segment) of every path after ``prefix`` (a regex) in ``text``'s code."""
    body = code(text)
    out = []
    for m in re.finditer(prefix, body):
        line = body.count("\n", 0, m.start()) + 1
        out += [(line, h) for h in _heads(body[m.end() :])]
    return out


def upward(path: Path, layer: str) -> list[str]:
    above = set(LAYERS[LAYERS.index(layer) + 1 :])
    found = []
    for line, head in uses(path.read_text(), r"\b(?:crate|super(?:::super)+)::"):
        if ROOT_NAMES.get(head, head) in above:
            found.append(f"{path.relative_to(SRC)}:{line}: crate::{head}")
    return found


@pytest.mark.parametrize("layer", LAYERS)
def test_a_layer_uses_only_the_layers_below_it(layer):
    files = sorted((SRC / layer).rglob("*.rs"))
    assert files, f"no module in {layer}/"
    found = [hit for f in files for hit in upward(f, layer)]
    assert not found, "\n".join(found)


def reexports(mod_rs: str) -> dict[str, str]:
    """name -> module of every ``pub use module::{...}`` in infer/mod.rs."""
    out = {}
    for m in re.finditer(r"pub use (\w+)::", code(mod_rs)):
        rest = code(mod_rs)[m.end() :]
        for name in _heads(rest):
            out[name] = m.group(1)
    return out


def test_the_reconstruction_modules_point_down():
    names = reexports((SRC / "infer" / "mod.rs").read_text())
    found = []
    for f in sorted((SRC / "infer").rglob("*.rs")):
        allowed = INFER[f.stem]
        text = f.read_text()
        # an inline test module (last in its file) names its own file as super
        outer = text.split("\nmod tests {", 1)[0]
        for line, head in uses(text, r"\bcrate::infer::") + uses(outer, r"\bsuper::"):
            used = names.get(head, head)
            if (used in INFER or used == "*") and used != f.stem and used not in allowed:
                found.append(f"infer/{f.name}:{line}: uses {used} ({head})")
    assert not found, "\n".join(found)


def test_the_checks_find_upward_paths(tmp_path):
    text = (
        "use crate::{simd::lanes::Real, infer::Item}; // crate::mc in a comment\n"
        '/// [`crate::mc::Study`]\nlet s = "crate::mc";\n'
        "use super::super::mc::Study;\nuse crate::{\n    kernel,\n    stats::Accumulator,\n};\n"
    )
    assert uses(text, r"\b(?:crate|super(?:::super)+)::") == [(1, "simd"), (1, "infer"), (4, "mc"), (5, "kernel"), (5, "stats")]
    f = tmp_path / "physics" / "x.rs"
    f.parent.mkdir()
    f.write_text(text)
    global SRC
    old, SRC = SRC, tmp_path
    try:
        assert upward(f, "physics") == [
            "physics/x.rs:1: crate::infer",
            "physics/x.rs:4: crate::mc",
            "physics/x.rs:5: crate::stats",
        ]
        assert upward(f, "infer") == []
    finally:
        SRC = old
    names = reexports("pub use smc::{ess_of_log, Smc};\npub use problem::{Problem, RecordLayout};\n")
    assert names == {"ess_of_log": "smc", "Smc": "smc", "Problem": "problem", "RecordLayout": "problem"}
