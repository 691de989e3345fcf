"""The bringup's probe: its own rclpy node on the run's domain, for readiness by discovery
and progress from the simulator's /diagnostics (used by graph/bringup.py)."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

from ductbot_bringup.graph import external as driver_side
from ductbot_control.core.command_auth import CommandKey
from ductbot_control.ros.topics import CLOCK, ODOM


class Probe:
    """The bringup's own rclpy node: discovery checks, and progress from the simulator's
    /diagnostics (sim time once per sim second, and its finish). It deliberately does not
    subscribe /clock: one more process woken at every step would slow the lockstep graph.

    Any node may publish /diagnostics, so a status is untrusted: a ``sim_time_s`` that is no
    finite number is ignored, and progress is any change of it (not only an increase: one
    stamp far ahead must not make the true ones look like a stall). With the run's ``key``
    (the simulator holds it) only statuses carrying its tag count, progress and ``finished``
    alike; the others are counted (``forged_statuses``, ``forged_finished`` of them claiming
    the finish) and ignored. Without a key (``--plant external`` without ``--command-key``:
    the probe then ends the run on wall time, not on ``finished``) every status counts.
    The probe stops spinning while the nodes stop (seconds); ``drain`` then counts the statuses
    that arrived meanwhile, so none that reached it is lost uncounted.

    /clock has at most one publisher in a run (the simulator, or a driver that publishes one):
    ``clock_publishers`` is the most the graph showed at any :meth:`note_clock_publishers`
    (a graph query, no subscription). More is another process on the run's domain; a
    plausible /clock from it (monotonic, near the run's) cannot be told apart per message
    (rclpy gives no publisher identity), so it is reported, not refused (docs/faults.md)."""

    def __init__(self, domain_id: int, key: CommandKey | None = None,
                 ros_args: Sequence[str] = ()) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        from ductbot_control.ros.diagnostics import authentic
        from ductbot_control.ros.qos import qos_for
        from ductbot_control.ros.topics import DIAGNOSTICS

        self.rclpy = rclpy
        self.context = rclpy.Context()
        # ros_args: its SROS2 enclave with --network secured (graph/network.py)
        rclpy.init(args=["ductbot_bringup", "--ros-args", *ros_args] if ros_args else None,
                   context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("ductbot_bringup", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.sim_time_s = -1.0
        self.last_progress = time.monotonic()
        self.first_status_wall: float | None = None  # wall time of the simulator's step-0 status
        self.finished_wall: float | None = None  # wall time the plant reported its finish
        self.plant_finished = False
        self.anchored_s: float | None = None  # see watch_anchor
        self.forged_statuses = self.forged_finished = 0
        self.clock_publishers = 0

        def on_diagnostics(msg: DiagnosticArray) -> None:
            for status in msg.status:
                if not status.name.startswith("platform_sim"):
                    continue
                values = {kv.key: kv.value for kv in status.values}
                if key is not None and not authentic(status, key):
                    self.forged_statuses += 1
                    self.forged_finished += values.get("finished") == "True"
                    continue
                now = time.monotonic()
                if self.first_status_wall is None:
                    self.first_status_wall = now
                try:
                    t = float(values.get("sim_time_s", "nan"))
                except ValueError:
                    continue
                if math.isfinite(t) and t != self.sim_time_s:
                    self.sim_time_s, self.last_progress = t, now
                if values.get("finished") == "True" and not self.plant_finished:
                    self.plant_finished, self.finished_wall = True, now

        self._on_diagnostics = on_diagnostics
        self._diagnostics = self.node.create_subscription(
            DiagnosticArray, DIAGNOSTICS.name, on_diagnostics, qos_for(DIAGNOSTICS))

    def watch_odometry(self, watch: driver_side.OdometryWatch) -> None:
        """Feeds ``watch`` from /odom (external plant: the supervisor sees a driver die)."""
        from nav_msgs.msg import Odometry

        from ductbot_control.ros.qos import qos_for

        self.node.create_subscription(Odometry, ODOM.name,
                                      lambda msg: watch.received(time.monotonic()), qos_for(ODOM))

    def watch_anchor(self) -> None:
        """``anchored_s``: wall time (monotonic) the controller's /reference/anchor arrived."""
        from geometry_msgs.msg import PoseStamped

        from ductbot_control.ros.qos import qos_for
        from ductbot_control.ros.topics import REFERENCE_ANCHOR

        def on_anchor(msg: PoseStamped) -> None:
            if self.anchored_s is None:
                self.anchored_s = time.monotonic()

        self.node.create_subscription(PoseStamped, REFERENCE_ANCHOR.name, on_anchor,
                                      qos_for(REFERENCE_ANCHOR))

    def note_clock_publishers(self) -> None:
        self.clock_publishers = max(self.clock_publishers,
                                    self.node.count_publishers(CLOCK.name))

    def spin(self, timeout_s: float) -> None:
        self.executor.spin_once(timeout_sec=timeout_s)

    def subscribed(self, topics: Sequence[str], count: int = 1) -> bool:
        return all(self.node.count_subscribers(t) >= count for t in topics)

    def drain(self) -> None:
        """Handles every /diagnostics message waiting in the subscription's queue."""
        from ductbot_control.ros.hot_input import take

        while (taken := take(self._diagnostics)) is not None:
            self._on_diagnostics(taken[0])

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)
