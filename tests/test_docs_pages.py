"""Generated documentation pages are current: docs/cli.md is what docs/tools/cli_page.py
writes from the program's own help texts, and docs/case_files.md's field reference what
docs/tools/fields_page.py writes from crashmc.fields."""

from __future__ import annotations

import runpy
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_cli_page_is_current():
    gen = runpy.run_path(str(DOCS / "tools" / "cli_page.py"), run_name="cli_page")
    assert gen["page"]() == (DOCS / "cli.md").read_text(), "docs/cli.md is stale: run python docs/tools/cli_page.py"
    names = [n for n in gen["PROSE"]]
    text = (DOCS / "cli.md").read_text()
    for n in ("demo", "solve", "mc", "sweep", "find-pdof", "nhtsa", "figure", "cases"):
        assert f"## `crashmc {n}`" in text and n in names


def test_case_file_field_reference_is_current():
    gen = runpy.run_path(str(DOCS / "tools" / "fields_page.py"), run_name="fields_page")
    text = (DOCS / "case_files.md").read_text()
    assert gen["page"](text) == text, "docs/case_files.md is stale: run python docs/tools/fields_page.py"
    from crashmc.fields import FIELDS

    for f in FIELDS:  # every field of the table is on the page
        assert f"`{f.path.replace('{i}', 'N')}`" in text
