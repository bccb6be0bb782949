"""Deprecated alias of :mod:`crashmc.figures`, kept so that code written against it still runs.

``import crashmc.plots`` works silently; reading any of its names (``crashmc.plots.scene``,
``from crashmc.plots import save``) returns :mod:`crashmc.figures`'s object with a
:class:`DeprecationWarning`. ``FACE_NORMAL`` is :data:`crashmc.crush.FACES` and ``partition_scale``
is :func:`crashmc.impact.partition_scale`.
"""

from __future__ import annotations

import importlib
import warnings
from typing import Any

from crashmc import figures as _figures

#: names of this module that live outside crashmc.figures: (module, name there)
_ELSEWHERE = {"FACE_NORMAL": ("crashmc.crush", "FACES"), "partition_scale": ("crashmc.impact", "partition_scale")}

__all__ = list(_figures.__all__) + list(_ELSEWHERE)


def _moved(name: str) -> tuple[str, Any]:
    """(where ``name`` is now, its object) for a name of this module."""
    if name in _ELSEWHERE:
        module, attr = _ELSEWHERE[name]
        return f"{module}.{attr}", getattr(importlib.import_module(module), attr)
    try:
        return f"crashmc.figures.{name}", getattr(_figures, name)
    except AttributeError:
        raise AttributeError(f"module 'crashmc.plots' has no attribute {name!r}") from None


def __getattr__(name: str) -> Any:
    if name.startswith("__"):
        raise AttributeError(f"module 'crashmc.plots' has no attribute {name!r}")
    where, value = _moved(name)
    warnings.warn(f"crashmc.plots is deprecated: use {where}", DeprecationWarning, stacklevel=2)
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
