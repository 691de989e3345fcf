"""Safety contract of the ductbot nodes: real processes, real DDS on loopback.

platform_sim never applies a non-finite, out-of-range, stale or future command and zeroes the torque
when commands stop (realtime watchdog) or the controller dies (lockstep misses);
tracking_controller answers stale or non-finite odometry with zero torque and an ERROR status;
bad parameters are refused at start (non-zero exit naming the parameter) and at runtime (value
kept); the tracking law switches at runtime without disturbing the lockstep run.
Readiness is by discovery or by observed messages; every bound on time is a generous deadline.
"""

from __future__ import annotations

import math
import os
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

import ductbot_control.ros.topics as topics
from ductbot_bringup.graph.processes import ManagedProcess, ProcessGroup
from ductbot_control.core.params import load_platform_params

from discovery import spin_until

ROOT = Path(__file__).resolve().parents[2]


def node_default(package: str, node: str, key: str) -> float:
    """A node's parameter default from its package's config/<node>.yaml."""
    config = yaml.safe_load((ROOT / package / "config" / f"{node}.yaml").read_text())
    return float(config[node]["ros__parameters"][key])


TAU_MAX_NM = load_platform_params().tau_max_nm
COMMAND_TIMEOUT_S = node_default("ductbot_sim", "platform_sim", "command_timeout_s")
ODOM_TIMEOUT_S = node_default("ductbot_control", "tracking_controller", "odom_timeout_s")
MARGIN_S = 2.0               # generous: 2 shared cores
DISCOVERY_S = 20.0
SIM_STATUS = "platform_sim: command"
CONTROLLER_STATUS = "tracking_controller"


def executable(package: str, name: str) -> Path:
    return ROOT / "install" / package / "lib" / package / name


def start_node(processes: ProcessGroup, env: dict[str, str], log_dir: Path, package: str,
               name: str, *params: str) -> ManagedProcess:
    """Starts an installed node with ``-p name:=value`` for each of ``params``."""
    argv = [str(executable(package, name)), "--ros-args"]
    for p in params:
        argv += ["-p", p]
    return processes.start(name, argv, env, log_path=log_dir / f"{name}.log")


def log_text(proc: ManagedProcess) -> str:
    assert proc.log_path is not None
    return proc.log_path.read_text(errors="replace")


def values(status: Any) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class Probe:
    """The test node's view of the graph: subscriptions that record what they receive."""

    def __init__(self, node: Any) -> None:
        from ductbot_control.ros.qos import message_class, qos_for

        self.node = node
        self.clock_ns = -1
        self.received: dict[str, list[Any]] = {}
        self._message_class = message_class
        self._qos_for = qos_for

    def listen(self, *ts: topics.Topic) -> Probe:
        for t in ts:
            self.received.setdefault(t.name, [])
            self.node.create_subscription(self._message_class(t.type_name), t.name,
                                          lambda m, name=t.name: self._on(name, m),
                                          self._qos_for(t))
        return self

    def _on(self, name: str, msg: Any) -> None:
        if name == topics.CLOCK.name:
            self.clock_ns = stamp_ns(msg.clock)
        self.received[name].append(msg)

    def publisher(self, t: topics.Topic) -> Any:
        return self.node.create_publisher(self._message_class(t.type_name), t.name,
                                          self._qos_for(t))

    def truth(self, since: int = 0) -> list[Any]:
        return self.received[topics.SIM_TRUTH.name][since:]

    def statuses(self, name: str, since: int = 0) -> list[Any]:
        return [s for a in self.received[topics.DIAGNOSTICS.name][since:] for s in a.status
                if s.name == name]

    def mark(self, t: topics.Topic) -> int:
        return len(self.received[t.name])

    def until(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        return spin_until(self.node, predicate, timeout_s)


def applied(truth: Any) -> tuple[float, float]:
    return (truth.left_applied_nm, truth.right_applied_nm)


def torques(stamp: int, left: float, right: float) -> Any:
    from builtin_interfaces.msg import Time

    from ductbot_control.ros.qos import message_class

    msg = message_class(topics.WHEEL_TORQUES.type_name)(left_nm=left, right_nm=right)
    msg.header.stamp = Time(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000)
    msg.header.frame_id = "base_link"
    return msg


def assert_all_applied_within_limit(probe: Probe) -> None:
    for m in probe.truth():
        left, right = applied(m)
        assert math.isfinite(left) and math.isfinite(right), (left, right)
        assert abs(left) <= TAU_MAX_NM and abs(right) <= TAU_MAX_NM, (left, right)


def realtime_sim(processes: ProcessGroup, env: dict[str, str], tmp_path: Path,
                 ros_node: Any) -> tuple[ManagedProcess, Probe, Any]:
    """platform_sim in realtime alone, the probe listening, a /wheel_torques publisher matched."""
    probe = Probe(ros_node).listen(topics.CLOCK, topics.SIM_TRUTH, topics.DIAGNOSTICS)
    pub = probe.publisher(topics.WHEEL_TORQUES)
    sim = start_node(processes, env, tmp_path, "ductbot_sim", "platform_sim",
                     "time_mode:=realtime", "required_subscribers.odom:=0",
                     "required_subscribers.clock:=1", "required_subscribers.diagnostics:=1")
    # Matched command publisher, and sim time beyond a few command timeouts (stale stamps >= 0).
    assert probe.until(lambda: pub.get_subscription_count() >= 1
                       and probe.clock_ns > 5 * COMMAND_TIMEOUT_S * 1e9, DISCOVERY_S), (
        log_text(sim))
    return sim, probe, pub


def lockstep_graph(processes: ProcessGroup, env: dict[str, str], tmp_path: Path,
                   *sim_params: str) -> dict[str, ManagedProcess]:
    """platform_sim (lockstep) + reference_publisher + tracking_controller on sim time.

    The sim starts stepping only once the probe's /diagnostics reader is matched (the probe
    sees every status from the first).
    """
    return {
        "sim": start_node(processes, env, tmp_path, "ductbot_sim", "platform_sim",
                          "time_mode:=lockstep", "required_subscribers.diagnostics:=1",
                          *sim_params),
        "reference": start_node(processes, env, tmp_path, "ductbot_control",
                                "reference_publisher", "use_sim_time:=true"),
        "controller": start_node(processes, env, tmp_path, "ductbot_control",
                                 "tracking_controller", "use_sim_time:=true"),
    }


def graph_logs(procs: dict[str, ManagedProcess]) -> str:
    return "\n".join(f"--- {p.name}:\n{log_text(p)}" for p in procs.values())


def call(node: Any, future: Any, timeout_s: float = 10.0) -> Any:
    assert spin_until(node, future.done, timeout_s), "no answer from the parameter service"
    return future.result()


# --- 1. platform_sim rejects bad commands ---------------------------------------------------
def test_sim_rejects_nonfinite_out_of_range_and_stale_commands(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path) -> None:
    sim, probe, pub = realtime_sim(processes, ros_env, tmp_path, ros_node)
    now = probe.clock_ns
    nonfinite = [(math.nan, 0.1), (0.1, math.nan), (math.inf, -math.inf)]
    out_of_range = [(TAU_MAX_NM + 1e-3, 0.0), (0.0, -1.5 * TAU_MAX_NM), (100.0, 100.0)]
    stale_stamps = [now - 2 * round(COMMAND_TIMEOUT_S * 1e9), 0, now - round(0.9 * now)]
    # 1 h ahead on sim time, and the wall clock while the sim runs on sim time
    future_stamps = [now + 3_600_000_000_000, time.time_ns()]
    for left, right in nonfinite + out_of_range:
        pub.publish(torques(now, left, right))
    for stamp in stale_stamps + future_stamps:
        pub.publish(torques(stamp, 0.5, 0.5))

    def counted() -> bool:
        v = [values(s) for s in probe.statuses(SIM_STATUS)]
        return any(int(x["rejected_nonfinite"]) >= len(nonfinite)
                   and int(x["rejected_out_of_range"]) >= len(out_of_range)
                   and int(x["rejected_stale"]) >= len(stale_stamps)
                   and int(x["rejected_future"]) >= len(future_stamps) for x in v)

    assert probe.until(counted, 10.0), [values(s) for s in probe.statuses(SIM_STATUS)]
    last = values(probe.statuses(SIM_STATUS)[-1])
    # Only this test publishes commands: the non-finite and out-of-range counts are exact.
    assert int(last["rejected_nonfinite"]) == len(nonfinite)
    assert int(last["rejected_out_of_range"]) == len(out_of_range)
    assert int(last["rejected_future"]) == len(future_stamps)
    # No valid command yet: everything applied so far is exactly zero.
    assert probe.truth() and all(applied(m) == (0.0, 0.0) for m in probe.truth())

    valid = (0.3, -0.2)
    before = probe.mark(topics.SIM_TRUTH)
    # 50 Hz, stamped with the sim's latest /clock (fresh), until it shows
    ros_node.create_timer(0.02, lambda: pub.publish(torques(probe.clock_ns, *valid)))
    assert probe.until(lambda: any(applied(m) == valid for m in probe.truth(before)), 10.0), (
        log_text(sim))
    assert_all_applied_within_limit(probe)
    assert {applied(m) for m in probe.truth()} <= {(0.0, 0.0), valid}
    assert sim.poll() is None


# --- 2. realtime command watchdog ------------------------------------------------------------
def test_sim_without_commands_applies_zero_and_trips_the_watchdog_after_the_timeout(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path) -> None:
    sim, probe, _ = realtime_sim(processes, ros_env, tmp_path, ros_node)  # sends nothing
    first = values(probe.statuses(SIM_STATUS)[0])
    # step 0: no command yet, but none is overdue either
    assert (first["sim_time_s"], first["watchdog_active"]) == ("0.000", "False")
    assert probe.until(lambda: any(values(s)["watchdog_active"] == "True"
                                   for s in probe.statuses(SIM_STATUS)), MARGIN_S)
    tripped = next(values(s) for s in probe.statuses(SIM_STATUS)
                   if values(s)["watchdog_active"] == "True")
    assert tripped["watchdog_trips"] == "1"
    # not at the first step without a command (sim time lags wall time on a loaded machine,
    # so the bound is loose: the trip comes command_timeout_s = 0.2 s of wall time later)
    assert float(tripped["sim_time_s"]) > 0.02
    assert all(applied(m) == (0.0, 0.0) for m in probe.truth())
    assert sim.poll() is None


def test_sim_watchdog_zeroes_torque_when_commands_stop_and_recovers(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path) -> None:
    from diagnostic_msgs.msg import DiagnosticStatus

    sim, probe, pub = realtime_sim(processes, ros_env, tmp_path, ros_node)
    command: list[tuple[float, float]] = [(0.4, 0.4)]  # empty: not sending

    def send() -> None:
        if command:
            pub.publish(torques(probe.clock_ns, *command[0]))

    ros_node.create_timer(0.02, send)  # 50 Hz, stamped with the sim's latest /clock

    def follows(tau: tuple[float, float], since_truth: int, since_diag: int) -> bool:
        return (any(applied(m) == tau for m in probe.truth(since_truth))
                and any(values(s)["watchdog_active"] == "False"
                        for s in probe.statuses(SIM_STATUS, since_diag)))

    assert probe.until(lambda: follows((0.4, 0.4), 0, 0), 10.0), log_text(sim)

    command.clear()
    t_truth, t_diag = probe.mark(topics.SIM_TRUTH), probe.mark(topics.DIAGNOSTICS)

    def zeroed() -> bool:
        return (any(applied(m) == (0.0, 0.0) for m in probe.truth(t_truth))
                and any(values(s)["watchdog_active"] == "True"
                        and s.level == DiagnosticStatus.ERROR
                        for s in probe.statuses(SIM_STATUS, t_diag)))

    assert probe.until(zeroed, COMMAND_TIMEOUT_S + MARGIN_S), (
        [applied(m) for m in probe.truth(t_truth)][-5:], probe.statuses(SIM_STATUS, t_diag))
    # Once zero, it stays zero while no command comes.
    stopped = [applied(m) for m in probe.truth(t_truth)]
    first_zero = stopped.index((0.0, 0.0))
    assert probe.until(lambda: probe.mark(topics.SIM_TRUTH) > t_truth + first_zero + 20, 5.0)
    assert all(a == (0.0, 0.0) for a in [applied(m) for m in probe.truth(t_truth)][first_zero:])

    command.append((-0.3, 0.5))
    r_truth, r_diag = probe.mark(topics.SIM_TRUTH), probe.mark(topics.DIAGNOSTICS)
    assert probe.until(lambda: follows((-0.3, 0.5), r_truth, r_diag), 10.0), (
        probe.statuses(SIM_STATUS, r_diag))
    assert_all_applied_within_limit(probe)
    assert sim.poll() is None


# --- 3. controller killed in lockstep ---------------------------------------------------------
def test_lockstep_sim_applies_zero_torque_after_the_controller_is_killed(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path) -> None:
    probe = Probe(ros_node).listen(topics.CLOCK, topics.SIM_TRUTH, topics.DIAGNOSTICS)
    procs = lockstep_graph(processes, ros_env, tmp_path, "lockstep_timeout_s:=0.3")
    # The controller drives (non-zero torque applied) and sim time passed 1 s.
    assert probe.until(lambda: probe.clock_ns > 1_000_000_000
                       and any(applied(m) != (0.0, 0.0) for m in probe.truth()), 60.0), (
        probe.clock_ns, len(probe.truth()), graph_logs(procs))

    def misses(since: int = 0) -> list[int]:
        return [int(values(s)["lockstep_misses"]) for s in probe.statuses(SIM_STATUS, since)]

    # Kill while commands flow (no miss in progress): the miss it causes is then reported at
    # once (the watchdog's False -> True status), not only with the 1 Hz (sim time) status.
    assert probe.until(lambda: values(probe.statuses(SIM_STATUS)[-1])["watchdog_active"]
                       == "False", 10.0), [values(s) for s in probe.statuses(SIM_STATUS)]
    misses_before = max(misses(), default=0)
    controller = procs["controller"]
    os.kill(controller.pid, signal.SIGKILL)
    assert controller.popen.wait(timeout=10) == -signal.SIGKILL
    k_truth, k_diag = probe.mark(topics.SIM_TRUTH), probe.mark(topics.DIAGNOSTICS)

    def zero_and_missed() -> bool:
        after = [applied(m) for m in probe.truth(k_truth)]
        return (len(after) >= 3 and after[-3:] == [(0.0, 0.0)] * 3
                and max(misses(k_diag), default=0) > misses_before)

    assert probe.until(zero_and_missed, 10.0), (
        [applied(m) for m in probe.truth(k_truth)][-5:], misses(k_diag), log_text(procs["sim"]))
    # Zero torque persists: three more steps, all zero. (Not "every step after the kill": on a
    # loaded machine a slow answer before the kill can also time out, and its zero step may
    # still be in flight when the kill is marked.)
    zero_from = len(probe.truth(k_truth)) - 3
    assert probe.until(lambda: len(probe.truth(k_truth)) >= zero_from + 6, 10.0)
    assert all(applied(m) == (0.0, 0.0) for m in probe.truth(k_truth)[zero_from:])
    assert any(values(s)["watchdog_active"] == "True" for s in probe.statuses(SIM_STATUS, k_diag))
    assert_all_applied_within_limit(probe)
    assert procs["sim"].poll() is None


# --- 4. controller: stale and non-finite odometry --------------------------------------------
def test_controller_answers_stale_and_nonfinite_odometry_with_zero_torque(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path) -> None:
    from diagnostic_msgs.msg import DiagnosticStatus
    from nav_msgs.msg import Odometry

    probe = Probe(ros_node).listen(topics.WHEEL_TORQUES, topics.DIAGNOSTICS)
    odom_pub = probe.publisher(topics.ODOM)
    procs = {
        "reference": start_node(processes, ros_env, tmp_path, "ductbot_control",
                                "reference_publisher"),
        "controller": start_node(processes, ros_env, tmp_path, "ductbot_control",
                                 "tracking_controller"),
    }
    # The controller subscribes /odom once it has the reference and a /wheel_torques reader.
    assert probe.until(lambda: odom_pub.get_subscription_count() >= 1, DISCOVERY_S), (
        graph_logs(procs))

    def odom(k: int, x_m: float = -0.02) -> Odometry:
        msg = Odometry()
        msg.header.stamp.nanosec = k * 10_000_000  # k control periods of 10 ms
        msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
        msg.pose.pose.position.x, msg.pose.pose.position.y = x_m, 0.05
        msg.pose.pose.orientation.w = 1.0
        return msg

    sent = [k * 10_000_000 for k in range(1, 6)]
    for k in range(1, 6):
        odom_pub.publish(odom(k))

    def answers(since: int = 0) -> dict[int, Any]:
        return {stamp_ns(m.header.stamp): m
                for m in probe.received[topics.WHEEL_TORQUES.name][since:]}

    assert probe.until(lambda: set(sent) <= set(answers()), 10.0), graph_logs(procs)
    t_cmd, t_diag = probe.mark(topics.WHEEL_TORQUES), probe.mark(topics.DIAGNOSTICS)

    def stale_reported() -> bool:
        zero = any((m.left_nm, m.right_nm) == (0.0, 0.0) and t not in sent
                   for t, m in answers(t_cmd).items())
        error = any(s.level == DiagnosticStatus.ERROR
                    for s in probe.statuses(CONTROLLER_STATUS, t_diag))
        return zero and error

    assert probe.until(stale_reported, ODOM_TIMEOUT_S + MARGIN_S), (
        list(answers(t_cmd).values()), probe.statuses(CONTROLLER_STATUS, t_diag))
    stale_cmds = [m for t, m in answers(t_cmd).items() if t not in sent]
    assert all((m.left_nm, m.right_nm) == (0.0, 0.0) for m in stale_cmds)

    nan_stamp = 6 * 10_000_000
    n_cmd, n_diag = probe.mark(topics.WHEEL_TORQUES), probe.mark(topics.DIAGNOSTICS)
    odom_pub.publish(odom(6, x_m=math.nan))

    def nan_rejected() -> bool:
        reply = answers(n_cmd).get(nan_stamp)
        counted = any(int(values(s)["rejected_nonfinite"]) == 1
                      for s in probe.statuses(CONTROLLER_STATUS, n_diag))
        return reply is not None and counted

    assert probe.until(nan_rejected, 5.0), (
        list(answers(n_cmd).values()), probe.statuses(CONTROLLER_STATUS, n_diag))
    reply = answers(n_cmd)[nan_stamp]
    assert (reply.left_nm, reply.right_nm) == (0.0, 0.0)
    assert procs["controller"].poll() is None


# --- 5. parameters -------------------------------------------------------------------------------
@pytest.mark.parametrize("override, name", [("brush.F_p_n:=-5.0", "brush.F_p_n"),
                                            ("platform.m_kg:=nan", "platform.m_kg")])
def test_sim_refuses_a_bad_parameter_at_start_naming_it(
        override: str, name: str, ros_env: dict[str, str], processes: ProcessGroup,
        tmp_path: Path) -> None:
    sim = start_node(processes, ros_env, tmp_path, "ductbot_sim", "platform_sim", override)
    code = sim.popen.wait(timeout=30)
    sim.close_log()
    text = log_text(sim)
    assert code != 0, text
    assert name in text, text


def test_sim_refuses_a_bad_runtime_parameter_and_accepts_a_good_one(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path) -> None:
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    sim = start_node(processes, ros_env, tmp_path, "ductbot_sim", "platform_sim")
    client = AsyncParameterClient(ros_node, "platform_sim")
    assert client.wait_for_services(timeout_sec=DISCOVERY_S), log_text(sim)

    def get(name: str) -> float:
        return float(call(ros_node, client.get_parameters([name])).values[0].double_value)

    m_kg = get("platform.m_kg")
    refused = call(ros_node, client.set_parameters([Parameter("platform.m_kg", value=-1.0)]))
    assert not refused.results[0].successful
    assert "m_kg" in refused.results[0].reason
    assert get("platform.m_kg") == m_kg

    f_p_n = get("brush.F_p_n")
    accepted = call(ros_node, client.set_parameters([Parameter("brush.F_p_n",
                                                               value=f_p_n + 5.0)]))
    assert accepted.results[0].successful, accepted.results[0].reason
    assert get("brush.F_p_n") == f_p_n + 5.0
    assert sim.poll() is None


# --- 6. runtime controller switch -----------------------------------------------------------
def test_controller_switches_law_at_runtime_and_the_run_continues(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path) -> None:
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    probe = Probe(ros_node).listen(topics.CLOCK, topics.TRACKING_ERROR, topics.DIAGNOSTICS)
    procs = lockstep_graph(processes, ros_env, tmp_path)
    errors = probe.received[topics.TRACKING_ERROR.name]
    assert probe.until(lambda: probe.clock_ns > 500_000_000 and bool(errors), 60.0), (
        graph_logs(procs))
    assert {e.controller for e in errors} == {"pd_backstepping"}

    client = AsyncParameterClient(ros_node, "tracking_controller")
    assert client.wait_for_services(timeout_sec=DISCOVERY_S)
    result = call(ros_node, client.set_parameters([Parameter("controller",
                                                             value="backstepping")]))
    assert result.results[0].successful, result.results[0].reason
    switched_at = probe.clock_ns
    s_err, s_diag = probe.mark(topics.TRACKING_ERROR), probe.mark(topics.DIAGNOSTICS)

    def continued() -> bool:
        return (probe.clock_ns > switched_at + 1_500_000_000
                and any(stamp_ns(s.header.stamp) > switched_at + 1_000_000_000
                        for s in probe.received[topics.DIAGNOSTICS.name][s_diag:]
                        if any(st.name == SIM_STATUS for st in s.status))
                and bool(probe.statuses(CONTROLLER_STATUS, s_diag)))  # 1 Hz of wall time

    assert probe.until(continued, 60.0), graph_logs(procs)
    later = [e.controller for e in errors[s_err:]]
    assert "backstepping" in later
    assert set(later[later.index("backstepping"):]) == {"backstepping"}
    sim_status = [values(s) for s in probe.statuses(SIM_STATUS)]
    assert all(v["lockstep_misses"] == "0" and v["watchdog_active"] == "False"
               for v in sim_status), sim_status
    assert any(values(s)["controller"] == "backstepping"
               for s in probe.statuses(CONTROLLER_STATUS, s_diag))
    assert all(p.poll() is None for p in procs.values()), graph_logs(procs)
