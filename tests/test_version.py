"""The version has one source, Cargo.toml's [workspace.package] version: the package metadata
(maturin), ``crashmc.__version__`` and ``crashmc --version`` all read it."""

from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

import crashmc
from crashmc.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _toml(name: str) -> dict:
    return tomllib.loads((ROOT / name).read_text())


def test_version_is_cargo_workspace_version(capsys):
    cargo = _toml("Cargo.toml")["workspace"]["package"]["version"]
    assert main(["--version"]) == 0
    printed = capsys.readouterr().out.strip()
    assert printed == f"crashmc {crashmc.__version__}"
    assert crashmc.__version__ == cargo


def test_pyproject_takes_the_version_from_cargo():
    project = _toml("pyproject.toml")["project"]
    assert "version" not in project and "version" in project["dynamic"]
