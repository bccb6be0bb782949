"""Drawing geometry of the figures: a point of a crushed face in the body frame."""

from __future__ import annotations

__all__ = ["face_point"]


def face_point(pw: float, pc: float, face: str, width: float, a: float, b: float) -> tuple[float, float]:
    """Body-frame (x, y) (m; +x right, +y forward, docs/model.md §1) of the point at ``pw``
    along ``face`` (from its corner, clockwise, §6) and crush depth ``pc`` into it, on a
    vehicle of width ``width`` W_L, CG-to-front ``a`` and CG-to-rear ``b``."""
    if face == "front":
        return -width / 2 + pw, a - pc
    if face == "right":
        return width / 2 - pc, a - pw
    if face == "rear":
        return width / 2 - pw, -b + pc
    if face == "left":
        return -width / 2 + pc, -b + pw
    raise ValueError(f"face must be front/right/rear/left, got {face!r}")
