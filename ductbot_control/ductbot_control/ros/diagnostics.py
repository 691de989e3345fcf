"""diagnostic_msgs helpers shared by the ductbot nodes."""

from __future__ import annotations

from collections.abc import Mapping

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from ductbot_control.core.command_auth import (
    STATUS_TAG_KEY,
    CommandKey,
    status_authentic,
    tag_status,
)

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def diagnostic_array(stamp: Time, name: str, hardware_id: str, level: bytes, message: str,
                     values: Mapping[str, object],
                     key: CommandKey | None = None) -> DiagnosticArray:
    """One status; with ``key`` its last value is the run key's tag over it (``auth_tag``,
    docs/security.md), which the supervisor checks before it ends a run on ``finished``."""
    pairs = [(k, str(v)) for k, v in values.items()]
    if key is not None:
        pairs.append((STATUS_TAG_KEY, tag_status(key, name, level[0], message, pairs)))
    status = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                              values=[KeyValue(key=k, value=v) for k, v in pairs])
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp
    return array


def authentic(status: DiagnosticStatus, key: CommandKey) -> bool:
    """Whether ``status`` carries ``key``'s tag over its name, level, message and values."""
    level = status.level[0] if isinstance(status.level, bytes) and status.level else -1
    return level >= 0 and status_authentic(key, status.name, level, status.message,
                                           [(kv.key, kv.value) for kv in status.values])
