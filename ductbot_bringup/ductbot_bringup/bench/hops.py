"""Per-hop latency of a lockstep step, measured from the publishers' own send times.

A lockstep step is a chain of publications that carry the same stamp: the simulator's /odom,
the localizer's /localizer/odom (``feedback: localizer``), the controller's /wheel_torques,
and then the simulator's next /odom (stamp + one period). DDS puts the publisher's system-clock
send time on every sample (``source_timestamp``), so the difference of two send times in that
chain is one hop: transport to the next node plus that node's work before it publishes. The
samples are taken raw and late (every ~50 ms by the bringup loop: the send time does not change
with the taking), so the measurement adds one best-effort reader to each of these topics and no
work to the nodes (no acknowledgements, no deserialisation beyond the stamp). The readers are
created once the simulator is stepping (its first status): created earlier they would count
as the estimate's and /odom's subscribers in the nodes' readiness checks.
"""

from __future__ import annotations

import struct
from typing import Any

import numpy as np

from ductbot_control.ros import topics

# hop name -> (earlier topic, later topic, stamp offset of the later sample in periods)
HOPS: dict[str, tuple[str, str, int]] = {
    "odom_to_estimate": (topics.ODOM.name, topics.LOCALIZER_ODOM.name, 0),
    "estimate_to_torque": (topics.LOCALIZER_ODOM.name, topics.WHEEL_TORQUES.name, 0),
    "odom_to_torque": (topics.ODOM.name, topics.WHEEL_TORQUES.name, 0),
    "torque_to_odom": (topics.WHEEL_TORQUES.name, topics.ODOM.name, 1),
}
_DEPTH = 1000  # samples queued between two takes (a 50 ms take period at up to 20 kHz)


def header_stamp_ns(cdr: bytes) -> int | None:
    """The ``header.stamp`` of a serialised message whose first field is a std_msgs/Header
    (4-byte CDR encapsulation, then int32 sec, uint32 nanosec); None if it is too short or of
    an unknown encapsulation."""
    if len(cdr) < 12 or cdr[0] != 0 or cdr[1] not in (0, 1):
        return None
    sec, nanosec = struct.unpack_from("<iI" if cdr[1] == 1 else ">iI", cdr, 4)
    return int(sec) * 1_000_000_000 + int(nanosec)


class HopProbe:
    """Raw best-effort subscriptions on ``node`` to the chain's topics; :meth:`take` is called
    periodically, :meth:`percentiles_ms` at the end.

    Parameters
    ----------
    context
        The rclpy context of the run's domain (the bringup probe's); the readers live on a
        node of their own that no executor spins (an executor would take the samples).
    period_ns
        The control period [ns]: the stamp step from one /odom to the next.
    with_estimate
        The graph has a localizer (``feedback: localizer``): hops through /localizer/odom.
    """

    def __init__(self, context: Any, period_ns: int, with_estimate: bool) -> None:
        import rclpy
        from nav_msgs.msg import Odometry
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        from ductbot_msgs.msg import WheelTorques

        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=_DEPTH,
                         reliability=ReliabilityPolicy.BEST_EFFORT)
        kinds: dict[str, Any] = {topics.ODOM.name: Odometry,
                                 topics.WHEEL_TORQUES.name: WheelTorques}
        if with_estimate:
            kinds[topics.LOCALIZER_ODOM.name] = Odometry
        self.period_ns = period_ns
        self.hops = {name: hop for name, hop in HOPS.items()
                     if hop[0] in kinds and hop[1] in kinds}
        self.sent_ns: dict[str, dict[int, int]] = {name: {} for name in kinds}
        self.node = rclpy.create_node("ductbot_bench_hops", context=context)
        self.subs = [(name, self.node.create_subscription(cls, name, _never_called, qos,
                                                          raw=True))
                     for name, cls in kinds.items()]

    def take(self) -> None:
        """Takes every waiting sample and keeps its stamp's first send time."""
        for name, sub in self.subs:
            sent = self.sent_ns[name]
            while True:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    break
                stamp_ns = header_stamp_ns(taken[0])
                source_ns = taken[1].get("source_timestamp")
                if stamp_ns is not None and source_ns:
                    sent.setdefault(stamp_ns, int(source_ns))

    def latencies_ms(self, hop: str) -> np.ndarray:
        """The hop's latency [ms] for every stamp seen on both of its topics."""
        first, second, offset = self.hops[hop]
        a, b = self.sent_ns[first], self.sent_ns[second]
        shift = offset * self.period_ns
        return np.array([(b[s + shift] - t) * 1e-6 for s, t in a.items() if s + shift in b])

    def percentiles_ms(self) -> dict[str, dict[str, float]]:
        """``{"p50": {hop: ms}, "p99": {hop: ms}}`` over the run (hops with samples only)."""
        out: dict[str, dict[str, float]] = {"p50": {}, "p99": {}}
        for hop in self.hops:
            ms = self.latencies_ms(hop)
            if ms.size:
                out["p50"][hop], out["p99"][hop] = (float(v) for v in
                                                    np.percentile(ms, [50.0, 99.0]))
        return out

    def close(self) -> None:
        self.node.destroy_node()


def _never_called(_msg: object) -> None:
    """The readers' callback: no executor spins their node (HopProbe.take takes the samples)."""
