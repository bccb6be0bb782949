"""Exceptions raised by crashmc.

``InputError`` (an argument breaks a rule; ``arg`` names it, ``rule`` states the rule) and
``InternalError`` (a failure inside the Rust core) are defined in the binding, which raises
them; the warnings are Python's.
"""

from __future__ import annotations

from crashmc._core import InputError, InternalError

__all__ = ["InputError", "InternalError", "PlausibilityWarning", "UnusedInputWarning"]


class PlausibilityWarning(UserWarning):
    """An input inside its valid range but outside the range real vehicles and crashes take
    (docs/case_files.md, the plausibility envelope): the result is computed and carries the
    warning, and ``warnings.simplefilter("error", PlausibilityWarning)`` (``--strict`` on the
    command line) refuses it instead.

    ``field`` names the input as the user wrote it, ``value`` is its value in the user's unit
    (text), ``rule`` the envelope it leaves and ``where`` the file and line of a case file.
    """

    def __init__(self, field: str, value: str, rule: str, where: str = ""):
        self.field, self.value, self.rule, self.where = field, value, rule, where
        super().__init__(f"{where + ': ' if where else ''}{field} = {value} {rule}")


class UnusedInputWarning(PlausibilityWarning):
    """An input that no method of this calculation uses (``theta_n`` for the energy method, a
    crash3 case's ``energy``): the result does not depend on it, which the user should know. A
    PlausibilityWarning, so ``--strict`` refuses it too."""
