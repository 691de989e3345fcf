"""The bench's hop probe (ductbot_bringup.bench.hops): stamps read from serialised messages,
hops paired by stamp (and the next period's /odom for the simulator's hop)."""

from __future__ import annotations

import numpy as np
import pytest
import rclpy
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message

from ductbot_bringup.bench.hops import HopProbe, header_stamp_ns
from ductbot_control import control_messages as cm
from ductbot_control.ros import topics

PERIOD_NS = 10_000_000


@pytest.mark.parametrize("stamp_ns", [0, 7, 10_000_000, 61_999_999_999])
def test_the_stamp_is_read_from_the_serialised_header(stamp_ns: int) -> None:
    odom = Odometry()
    odom.header.stamp = cm.time_msg(stamp_ns)
    assert header_stamp_ns(serialize_message(odom)) == stamp_ns
    assert header_stamp_ns(serialize_message(cm.wheel_torques(stamp_ns, None))) == stamp_ns


@pytest.mark.parametrize("data", [b"", b"\x00\x01\x00\x00", b"\x07\x07" + bytes(10)])
def test_a_short_or_foreign_payload_has_no_stamp(data: bytes) -> None:
    assert header_stamp_ns(data) is None


def test_hops_pair_the_send_times_of_one_stamp(ros_domain: int) -> None:
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    try:
        probe = HopProbe(context, PERIOD_NS, with_estimate=True)
        try:
            steps = range(0, 5 * PERIOD_NS, PERIOD_NS)
            # /odom at t, estimate 1 ms later, torque 1.5 ms after it, next /odom 0.5 ms later
            probe.sent_ns[topics.ODOM.name] = {s: 10 * s for s in steps}
            probe.sent_ns[topics.LOCALIZER_ODOM.name] = {s: 10 * s + 1_000_000 for s in steps}
            probe.sent_ns[topics.WHEEL_TORQUES.name] = {s: 10 * s + 2_500_000
                                                        for s in steps[:-1]}
            p = probe.percentiles_ms()
            assert p["p50"] == pytest.approx({"odom_to_estimate": 1.0,
                                              "estimate_to_torque": 1.5,
                                              "odom_to_torque": 2.5,
                                              "torque_to_odom": 97.5})
            # the last /odom was never answered: no torque hop for it
            assert np.size(probe.latencies_ms("odom_to_torque")) == 4
        finally:
            probe.close()
    finally:
        rclpy.try_shutdown(context=context)
