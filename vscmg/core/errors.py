"""Error types of the VSCMG core."""

from __future__ import annotations


class WorkbenchError(Exception):
    """The root of every error the workbench raises on purpose (the host's are in vscmg.errors)."""


class ParameterError(WorkbenchError, ValueError):
    """A parameter breaks a rule; the message names the variable and the rule.

    ``component`` is filled in by the FMU adapters (e.g. ``"Plant"``) so that the
    message a user sees names the block, the variable and the broken rule.
    """

    def __init__(self, variable: str, rule: str, component: str | None = None):
        self.variable = variable
        self.rule = rule
        self.component = component
        super().__init__(self._text())

    def _text(self) -> str:
        where = f"{self.component}: " if self.component else ""
        return f"{where}parameter '{self.variable}': {self.rule}"

    def in_component(self, component: str) -> ParameterError:
        """Return the same error, attributed to ``component``."""
        return ParameterError(self.variable, self.rule, component)
