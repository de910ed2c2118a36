"""The operator's MQTT link: topics, command parsing, replies, state, availability, preview.

See docs/mqtt.md for the wire format of every topic.
"""

from follow.mqtt.commands import (
    SCHEMA_VERSION,
    CancelCommand,
    Command,
    CommandError,
    CommandErrorKind,
    DisengageCommand,
    EngageCommand,
    HoldCommand,
    SelectCommand,
    SelectionKind,
    SetCommand,
    parse_command,
)
from follow.mqtt.errors import MqttLinkError
from follow.mqtt.link import LinkStats, MqttLink, SetValidator
from follow.mqtt.preview import encode_preview
from follow.mqtt.settings import MqttSettings, backoff_delay_s
from follow.mqtt.topics import COMMAND_NAMES, Topics

__all__ = [
    "COMMAND_NAMES",
    "SCHEMA_VERSION",
    "CancelCommand",
    "Command",
    "CommandError",
    "CommandErrorKind",
    "DisengageCommand",
    "EngageCommand",
    "HoldCommand",
    "LinkStats",
    "MqttLink",
    "MqttLinkError",
    "MqttSettings",
    "SelectCommand",
    "SelectionKind",
    "SetCommand",
    "SetValidator",
    "Topics",
    "backoff_delay_s",
    "encode_preview",
    "parse_command",
]
