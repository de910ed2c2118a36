"""Topic names of one vehicle under ``<prefix>/<vehicle_id>/``."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["COMMAND_NAMES", "Topics"]

COMMAND_NAMES = ("select", "cancel", "engage", "disengage", "hold", "set")


@dataclass(frozen=True)
class Topics:
    """The topics of one vehicle; ``base`` is ``<prefix>/<vehicle_id>``."""

    prefix: str
    vehicle_id: str

    def __post_init__(self) -> None:
        for label, part in (("prefix", self.prefix), ("vehicle_id", self.vehicle_id)):
            if not part or any(c in part for c in "#+\0") or part.startswith("/"):
                raise ValueError(f"invalid MQTT topic {label}: {part!r}")
        if "/" in self.vehicle_id:
            raise ValueError(f"vehicle_id must not contain '/': {self.vehicle_id!r}")

    @property
    def base(self) -> str:
        """``<prefix>/<vehicle_id>``."""
        return f"{self.prefix.rstrip('/')}/{self.vehicle_id}"

    @property
    def commands_filter(self) -> str:
        """The subscription filter for every command topic."""
        return f"{self.base}/cmd/#"

    def command(self, name: str) -> str:
        """The topic of command ``name`` (``select``, ``engage``, ...)."""
        return f"{self.base}/cmd/{name}"

    def command_suffix(self, topic: str) -> str | None:
        """The command name of a topic under ``cmd/``, or None if it is not one."""
        head = f"{self.base}/cmd/"
        return topic[len(head) :] if topic.startswith(head) else None

    @property
    def reply(self) -> str:
        """Replies to commands (not retained)."""
        return f"{self.base}/reply"

    @property
    def state(self) -> str:
        """The follow state (retained)."""
        return f"{self.base}/state"

    @property
    def availability(self) -> str:
        """``online`` / ``offline`` (retained; ``offline`` is the last will)."""
        return f"{self.base}/availability"

    @property
    def preview(self) -> str:
        """Small JPEG previews (not retained)."""
        return f"{self.base}/preview"
