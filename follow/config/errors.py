"""Config errors: one exception that names the file, the field and the reason."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ConfigError", "ConfigIssue"]


@dataclass(frozen=True)
class ConfigIssue:
    """One problem: the dotted field, the reason, and where it came from."""

    field: str
    reason: str
    origin: str  # a file name, or "--set" for a command-line override
    line: int | None = None  # 1-based YAML line where known

    def __str__(self) -> str:
        where = self.origin if self.line is None else f"{self.origin}:{self.line}"
        return f"{where}: {self.field or '<root>'}: {self.reason}"


class ConfigError(ValueError):
    """A config that cannot be used. ``str()`` lists every issue, one per line."""

    def __init__(self, issues: list[ConfigIssue]) -> None:
        self.issues = tuple(issues)
        lines = [str(i) for i in self.issues]
        super().__init__(
            "invalid config:\n  " + "\n  ".join(lines)
            if len(lines) > 1
            else f"invalid config: {lines[0]}"
            if lines
            else "invalid config"
        )

    @classmethod
    def single(cls, origin: str, field: str, reason: str, line: int | None = None) -> ConfigError:
        """An error with one issue."""
        return cls([ConfigIssue(field=field, reason=reason, origin=origin, line=line)])
