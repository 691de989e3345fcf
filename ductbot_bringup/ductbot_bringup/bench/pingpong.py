"""Bare rclpy ping-pong between two processes: the round-trip floor of a lockstep step.

``python -m ductbot_bringup.bench.pingpong pong`` answers every /bench/ping (nav_msgs/Odometry, what
the simulator sends each step) with a /bench/pong (ductbot_msgs/WheelTorques, what the
controller answers) carrying the same stamp. ``python -m ductbot_bringup.bench.pingpong ping N``
waits for the pong side by discovery, sends N pings one at a time (each after the previous
answer) and prints ``{"exchanges": N, "wall_s": ..., "exchanges_per_s": ...}`` as JSON.
"""

from __future__ import annotations

import json
import sys
import time

import rclpy
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from ductbot_control.ros.qos import qos_for
from ductbot_control.ros.topics import ODOM, WHEEL_TORQUES
from ductbot_msgs.msg import WheelTorques

PING, PONG = "/bench/ping", "/bench/pong"


class Pong(Node):
    def __init__(self) -> None:
        super().__init__("bench_pong")
        self.pub = self.create_publisher(WheelTorques, PONG, qos_for(WHEEL_TORQUES))
        self.create_subscription(Odometry, PING, self._on_ping, qos_for(ODOM))

    def _on_ping(self, msg: Odometry) -> None:
        answer = WheelTorques()
        answer.header.stamp = msg.header.stamp
        self.pub.publish(answer)


class Ping(Node):
    def __init__(self) -> None:
        super().__init__("bench_ping")
        self.pub = self.create_publisher(Odometry, PING, qos_for(ODOM))
        self.answered = -1
        self.sub = self.create_subscription(WheelTorques, PONG, self._on_pong,
                                            qos_for(WHEEL_TORQUES))

    def _on_pong(self, msg: WheelTorques) -> None:
        self.answered = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def ping(count: int) -> dict[str, float]:
    node = Ping()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    while node.pub.get_subscription_count() < 1 or node.sub.get_publisher_count() < 1:
        executor.spin_once(timeout_sec=0.02)
    msg = Odometry()
    start = time.perf_counter()
    for k in range(count):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k, 1_000_000_000)
        node.pub.publish(msg)
        while node.answered != k:
            executor.spin_once(timeout_sec=1.0)
    wall = time.perf_counter() - start
    node.destroy_node()
    return {"exchanges": count, "wall_s": wall, "exchanges_per_s": count / wall}


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    rclpy.init()
    try:
        if args[:1] == ["ping"]:
            print(json.dumps(ping(int(args[1]) if len(args) > 1 else 2000)), flush=True)
        elif args[:1] == ["pong"]:
            node = Pong()
            rclpy.spin(node)
        else:
            print("usage: pingpong ping [N] | pong", file=sys.stderr)
            return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
