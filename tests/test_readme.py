"""README's Python examples: each block runs on its own in a fresh interpreter, prints short,
human-readable lines, and prints what its comments say.

The convention the check reads: every ``print(...)`` of a block carries a comment saying what
it prints; the numbers in that comment (up to a ``;``, after which it may remark on them, e.g.
the published value) must be among the numbers printed by that call.
"""

from __future__ import annotations

import ast
import io
import json
import re
import subprocess
import sys
import tokenize
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"

#: run in the fresh interpreter: the block with print calls marked by their line, then the
#: values of the expressions given after the block's path, as JSON
DRIVER = r"""
import builtins, json, sys
path = sys.argv[1]
source = open(path, encoding="utf-8").read()
_print = builtins.print
def marked(*args, **kw):
    frame = sys._getframe(1)
    if kw.get("file") in (None, sys.stdout) and frame.f_code.co_filename == path:
        _print(f"\x00{frame.f_lineno}")
    _print(*args, **kw)
builtins.print = marked
namespace = {"__name__": "__main__"}
exec(compile(source, path, "exec"), namespace)
for expr in sys.argv[2:]:
    _print("\x00=" + json.dumps(eval(expr, namespace)))
"""

NUMBER = re.compile(r"(?<![\w.])[-+−]?\d[\d,]*(?:\.\d+)?(?![\w.])")


def blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def numbers(text: str) -> list[float]:
    return [float(t.replace("−", "-").replace(",", "")) for t in NUMBER.findall(text)]


def run_block(tmp_path: Path, block: str, exprs: tuple[str, ...] = ()) -> tuple[dict[int, list[str]], list, str]:
    """Run ``block`` alone in a fresh interpreter: (output lines by the print call's line,
    the values of ``exprs``, stderr)."""
    path = tmp_path / "block.py"
    path.write_text(block, encoding="utf-8")
    out = subprocess.run(
        [sys.executable, "-c", DRIVER, str(path), *exprs], capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    assert out.returncode == 0, f"the block fails on its own:\n{block}\n{out.stderr}"
    printed: dict[int, list[str]] = {}
    values = []
    line = 0
    for text in out.stdout.splitlines():
        if text.startswith("\x00="):
            values.append(json.loads(text[2:]))
        elif text.startswith("\x00"):
            line = int(text[1:])
            printed.setdefault(line, [])
        else:
            assert line, f"output not from one of the block's print calls: {text!r}"
            printed[line].append(text)
    return printed, values, out.stderr


def print_calls(block: str) -> list[tuple[int, int, str]]:
    """(first line, last line, comment) of every print call of ``block``."""
    comments: dict[int, str] = {}
    for tok in tokenize.generate_tokens(io.StringIO(block).readline):
        if tok.type == tokenize.COMMENT:
            comments[tok.start[0]] = tok.string.lstrip("#").strip()
    calls = []
    for node in ast.walk(ast.parse(block)):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "print":
            end = node.end_lineno or node.lineno
            text = " ".join(comments[n] for n in range(node.lineno, end + 1) if n in comments)
            calls.append((node.lineno, end, text))
    return sorted(calls)


#: what each example computes, beyond what it prints: (text that picks the block, expressions, check)
CHECKS = [
    (
        "crashmc.momentum(",
        ("m.delta_v1 / u.MPH", "en.v1 / u.MPH", "en.v2 / u.MPH"),
        lambda dv1, v1, v2: dv1 == pytest.approx(22.860, abs=5e-4) and v1 == pytest.approx(20.0) and v2 == pytest.approx(40.0),
    ),
    ("v2=0.0)", ("r.status == crashmc.Status.OK", "r.v1 > 0"), lambda ok, pos: ok and pos),
    ('mc.run("crash3", example_inputs()', ("result.complete", "result.n"), lambda done, n: done and n >= 100_000),
    (
        "infer.run(",
        (
            "post.ok",
            "[float(x) for x in post.quantile('v1', [0.05, 0.95])]",
            "[float(x) for x in post.prior_quantile('v1', [0.05, 0.95])]",
        ),
        # a usable posterior, much narrower than the prior
        lambda ok, q, prior: ok and q[1] - q[0] < 0.5 * (prior[1] - prior[0]),
    ),
    (
        "nhtsa.read_test(",
        ("dv.frame", "dv.y < 0", "result.complete", "len(table)"),
        # a frontal barrier test: ΔV backwards in crashmc's frame (y forward), every estimate summarized
        lambda frame, backwards, done, n: frame == "ground" and backwards and done and n >= 3,
    ),
]


def test_readme_has_the_examples_the_checks_read():
    bl = blocks()
    assert len(bl) >= 6
    for needle, _, _ in CHECKS:
        assert sum(needle in b for b in bl) == 1, f"exactly one README python block must hold {needle!r}"


@pytest.mark.parametrize("index", range(len(blocks())))
def test_finding11_readme_python_block_runs_alone_and_prints_what_its_comments_say(index, tmp_path):
    block = blocks()[index]
    checks = [(exprs, check) for needle, exprs, check in CHECKS if needle in block]
    exprs = tuple(e for ex, _ in checks for e in ex)
    printed, values, stderr = run_block(tmp_path, block, exprs)
    assert "Traceback" not in stderr
    lines = [t for out in printed.values() for t in out]
    # short and human-readable: no array reprs, no pages of output
    assert len(lines) <= 40, f"block {index} prints {len(lines)} lines"
    for t in lines:
        assert len(t) <= 160 and "array(" not in t and "np.float64(" not in t and not t.lstrip().startswith("["), t
    calls = print_calls(block)
    for first, last, comment in calls:
        out = next((printed[n] for n in range(first, last + 1) if n in printed), None)
        assert out is not None, f"README line {first} of block {index} printed nothing"
        assert comment, f"print on line {first} of block {index} has no comment saying what it prints"
        said = numbers(comment.split(";")[0])
        shown = numbers("\n".join(out))
        missing = [x for x in said if not any(abs(x - y) <= 1e-9 * max(1.0, abs(x)) for y in shown)]
        assert not missing, f"block {index}, line {first}: the comment says {missing}, the call prints {out}"
    i = 0
    for ex, check in checks:
        assert check(*values[i : i + len(ex)]), f"block {index}: {dict(zip(ex, values[i : i + len(ex)]))}"
        i += len(ex)


def test_finding11_readme_check_catches_a_block_that_leans_on_another(tmp_path):
    """The check runs each block in its own interpreter: a name from an earlier block fails it."""
    with pytest.raises(AssertionError, match="fails on its own"):
        run_block(tmp_path, "print(case)  # the case\n")


def test_finding11_readme_check_catches_a_comment_the_output_contradicts():
    block = 'x = 2\nprint(f"x {x}")  # x 3\n'
    ((first, _, comment),) = print_calls(block)
    assert first == 2 and numbers(comment.split(";")[0]) == [3.0]
    assert numbers("x 2") == [2.0] and numbers("A 72.2 ± 12.9 kN/m, J211 CFC 180, -0.06, 32,383") == [
        72.2,
        12.9,
        180,
        -0.06,
        32383,
    ]


def test_finding5_readme_crush_case_is_valid_as_written():
    """README's TOML crush case loads without a warning, solves with status OK (vehicle 2 is
    struck on its right side), and its study has every sample valid."""
    import warnings

    import crashmc
    from crashmc import workflow
    from crashmc.case import loads

    toml_blocks = re.findall(r"```toml\n(.*?)```", README.read_text(), re.S)
    assert toml_blocks, "README shows a case file"
    for text in toml_blocks:
        with warnings.catch_warnings():
            warnings.simplefilter("error", crashmc.PlausibilityWarning)
            case = loads(text, "README.md")
        out = workflow.solve(case)
        assert all(crashmc.Status(int(r.status)) == crashmc.Status.OK for k, r in out.items() if hasattr(r, "status")), out
        result = workflow.run_mc(case, samples=4096, seed=1)
        assert result.status_counts["ok"] == 4096, result.status_counts
