"""Messages lost before a callback saw them, from DDS publication sequence numbers. ROS-free
(platform_sim's /wheel_torques, the reference publisher's /reference/anchor)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class SequenceGaps:
    """Messages that never reached the node, from the publication sequence numbers.

    DDS numbers each publisher's samples from 1; a reliable KEEP_LAST reader whose queue
    overflows (a burst) overwrites the oldest unread samples without any QoS event (Fast DDS
    raises no ``message_lost`` for them: measured, docs/interfaces.md), so a gap in the numbers
    is the only trace (the numbers before the first arrival are ``before_first``: sent before
    the node matched, or overwritten before its first take). Messages carry no publisher id:
    the gaps are a measurement only while the topic has a single publisher (``measured``);
    with several, their numbers interleave.
    """

    lost: int = 0
    before_first: int | None = None  # first number - 1: sent before the first one arrived
    last_sequence: int | None = None
    measured: bool = True

    def seen(self, sequence: int | None, publishers: int) -> None:
        """A message with publication ``sequence`` arrived while ``publishers`` published."""
        if publishers > 1 or sequence is None:
            self.measured = self.measured and sequence is not None and publishers <= 1
            self.last_sequence = None
            return
        if self.before_first is None:
            self.before_first = sequence - 1
        elif self.last_sequence is not None and sequence > self.last_sequence + 1:
            self.lost += sequence - self.last_sequence - 1
        self.last_sequence = sequence
