"""The NHTSA tests shipped as package data, found by number or file name.

:func:`resolve` is how every entry point that takes a test's path reads what the user wrote:
an existing path wins; otherwise a shipped test's number (``10146``, ``7292``, ``07292``) or
file name (``v10146.zip``, ``v07292``) names the shipped zip; anything else is an error that
lists the shipped tests.
"""

from __future__ import annotations

import importlib.resources
import re
from pathlib import Path
from typing import Union

from crashmc.errors import InputError

__all__ = ["SHIPPED_TESTS", "shipped_test", "shipped_names", "resolve"]

#: the tests shipped as package data
SHIPPED_TESTS = (10146, 7292)

_NAME = re.compile(r"v?0*(\d+)(\.zip)?", re.IGNORECASE)


def _file_name(number: int) -> str:
    return f"v{number:05d}.zip"


def shipped_names() -> str:
    """The shipped tests as a user reads them: ``10146 (v10146.zip), 7292 (v07292.zip)``."""
    return ", ".join(f"{n} ({_file_name(n)})" for n in SHIPPED_TESTS)


def shipped_test(number: int) -> Path:
    """Path of a shipped test's zip (10146 or 7292)."""
    if isinstance(number, bool) or not isinstance(number, int) or number not in SHIPPED_TESTS:
        raise InputError("number", f"must be a shipped test's number (shipped: {shipped_names()})", number)
    return Path(str(importlib.resources.files("crashmc") / "data" / "nhtsa" / _file_name(number)))


def resolve(spec: Union[str, Path, int], what: str = "path") -> Path:
    """The path a test is read from: ``spec`` itself if it exists (an empty one never does),
    else the shipped test it names by number or file name (no folder part), else
    :class:`crashmc.InputError` naming ``what`` (the argument as the user wrote it) and
    listing the shipped tests."""
    if isinstance(spec, int) and not isinstance(spec, bool) and spec in SHIPPED_TESTS:
        return shipped_test(spec)
    if not isinstance(spec, (str, Path)):
        raise InputError(what, f"must be a path, or a shipped test's number (shipped: {shipped_names()})", spec)
    path = Path(spec)
    if str(spec).strip() and path.exists():
        return path
    m = _NAME.fullmatch(str(spec).strip())
    if m and int(m.group(1)) in SHIPPED_TESTS:
        return shipped_test(int(m.group(1)))
    raise InputError(
        what,
        "must be a test's zip, folder or .EV5 file that exists, or a shipped test by number or file name "
        f"(shipped: {shipped_names()})",
        str(spec),
    )
