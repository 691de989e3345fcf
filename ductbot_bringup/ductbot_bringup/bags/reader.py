"""Read rosbag2 bags (MCAP or sqlite3) of a ductbot run into the time-series columns of ``series``.

ROS-free: uses rosbags' ``AnyReader`` (opened by ``bag_files``), which reads the message schemas
stored in the bag, so a bag from ``ros2 bag record`` on a real robot works as well as one from
our recorder.

One sample per control period: the timeline is the header stamps of
``/controller/tracking_error`` (one per odometry sample). Every other topic is matched to it by
its own header stamp, holding the latest message with ``stamp <= t`` (exact match in the
lockstep simulation, zero-order hold on a real robot); before a topic's first message its columns
are NaN. Columns from topics the bag lacks are left out, as ``metrics.compute_metrics`` expects
(e.g. no ``/sim/truth`` on a real robot: no slip, ICR or wall-contact columns).

``t_s`` is the reference time: stamp minus the ``/reference/trajectory`` header stamp (the
reference's t = 0: sim time 0 in the simulator, the start time on a robot); in a bag without
the trajectory, the stamps as recorded.

Column sources (see ``series.COLUMNS``):
    /odom                       x_m, y_m, yaw_rad (from the quaternion), v_x_mps, v_y_mps,
                                omega_radps (twist in the body frame)
    /controller/tracking_error  e_x_m, e_y_m, e_yaw_rad, e_v_r_mps, e_v_c_mps, e_omega_c_radps,
                                icr_x_used_m
    /wheel_torques              tau_L/R_nm, tau_req_L/R_nm, sat_L/R
    /reference/trajectory       x_r_m, y_r_m, yaw_r_rad, v_r_mps, omega_r_radps (the
                                reference rebuilt from spec_yaml, sampled at t_s),
                                e_omega_r_radps = omega_r - omega
    /reference/state            the same columns, held, when the bag lacks the trajectory
    /sim/truth                  slip_1..4, icr_x_m, icr_y_m, wall_contact
    /brush/state                F_s_n, theta_rad
    /joint_states               omega_L/R_radps (velocity of wheel_front_left/right_joint;
                                ``series`` files them under /sim/truth, but encoders give them
                                on a real robot too)
    /ultrasonic/<name>          range_<name>_m, every ranger of the layouts (NaN outside
                                [min_range, max_range])

Without either, the reference pose is rebuilt from the errors by inverting
Eq. (16): [x_r - x, y_r - y] = R(phi) [e_x, e_y], phi_r = phi + e_phi, and v_r = e_v_r + v_x;
omega_r (and e_omega_r) then stay absent, TrackingError does not carry it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ductbot_bringup.bags.bag_files import BagError, bag_messages, open_reader, resolve_bag
from ductbot_bringup.offline import series as series_mod
from ductbot_control.core.references import Reference, make_reference
from ductbot_control.ros.topics import (
    BRUSH_STATE,
    DUCT_MARKERS,
    JOINT_STATES,
    ODOM,
    RANGER_LAYOUT_NAMES,
    REFERENCE_PATH,
    REFERENCE_STATE,
    REFERENCE_TRAJECTORY,
    SIM_TRUTH,
    SIM_TRUTH_ODOM,
    TRACKING_ERROR,
    WHEEL_TORQUES,
    ultrasonic,
)

REQUIRED_TOPICS: tuple[str, ...] = tuple(t.name for t in (ODOM, TRACKING_ERROR, WHEEL_TORQUES))
OPTIONAL_TOPICS: tuple[str, ...] = tuple(t.name for t in (
    JOINT_STATES, REFERENCE_TRAJECTORY, REFERENCE_STATE, REFERENCE_PATH, SIM_TRUTH, BRUSH_STATE,
    DUCT_MARKERS, SIM_TRUTH_ODOM, *(ultrasonic(name) for name in RANGER_LAYOUT_NAMES)))
_LINE_STRIP, _LINE_LIST = 4, 5  # visualization_msgs/Marker types drawn as duct walls
# wheel joints as platform_sim names them (ductbot_sim.sim_messages.WHEEL_JOINTS); the front
# and rear wheel of a side share the belt, so the front one gives the side's speed
WHEEL_JOINT_L, WHEEL_JOINT_R = "wheel_front_left_joint", "wheel_front_right_joint"


@dataclass(frozen=True)
class BagRun:
    """One run read from a bag: the series, plus geometry for the path figure."""

    name: str
    series: dict[str, np.ndarray]
    reference_path_xy: np.ndarray | None = None  # (n, 2) from /reference/path [m]
    wall_lines_xy: tuple[np.ndarray, ...] = ()   # each (k, 2) polyline from /duct/markers [m]
    topics: dict[str, int] = field(default_factory=dict)  # message count per topic
    horizon_s: float | None = None  # the reference's planned end (last trajectory sample) [s]
    reference_start: str | None = None  # its spec's ``start`` (anchored: t = 0 at the robot)



def _stamp_ns(msg: Any) -> int:
    stamp = msg.header.stamp
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def read_messages(path: str | Path, topics: Iterable[str]) -> dict[str, list[Any]]:
    """Deserialized messages of ``topics`` (those present in the bag), in log-time order.

    Raises BagError naming the missing topics if any of :data:`REQUIRED_TOPICS` is absent,
    or if the bag's records end early (a damaged file: suggest ``ductbot recover``).
    """
    bag = resolve_bag(path)
    reader = open_reader(bag)
    try:
        present = set(reader.topics)
        missing = [t for t in REQUIRED_TOPICS if t not in present]
        if missing:
            raise BagError(f"{bag}: bag lacks required topics: {', '.join(missing)}")
        wanted = [c for c in reader.connections if c.topic in set(topics)]
        out: dict[str, list[Any]] = {c.topic: [] for c in wanted}
        if not wanted:  # rosbags reads every connection when given none
            return out
        for connection, _, raw in bag_messages(reader, bag, wanted):
            out[connection.topic].append(reader.deserialize(raw, connection.msgtype))
        return out
    finally:
        reader.close()


def _timeline(messages: Sequence[Any]) -> tuple[np.ndarray, np.ndarray]:
    """Sorted unique stamps [ns] and, per stamp, the index of its last message (both empty
    for no messages)."""
    stamps = np.array([_stamp_ns(m) for m in messages], dtype=np.int64)
    if stamps.size == 0:
        return stamps, stamps
    order = np.argsort(stamps, kind="stable")
    sorted_ns = stamps[order]
    last = np.r_[sorted_ns[1:] != sorted_ns[:-1], True]  # duplicates: keep the last one
    return sorted_ns[last], order[last]


def _held(messages: Sequence[Any], t_ns: np.ndarray,
          fields: dict[str, Any]) -> dict[str, np.ndarray]:
    """Columns ``name -> getter(msg)`` sampled at ``t_ns`` by zero-order hold on header stamps
    (NaN before the first message: all NaN for a topic without messages)."""
    stamps, index = _timeline(messages)
    k = np.searchsorted(stamps, t_ns, side="right") - 1
    valid = k >= 0
    out: dict[str, np.ndarray] = {}
    for name, getter in fields.items():
        values = np.array([float(getter(messages[i])) for i in index], dtype=float)
        column = np.full(t_ns.shape, np.nan)
        column[valid] = values[k[valid]]
        out[name] = column
    return out


def _yaw(q: Any) -> float:
    return float(np.arctan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z)))


def _range(msg: Any) -> float:
    value = float(msg.range)
    inside = np.isfinite(value) and msg.min_range <= value <= msg.max_range
    return value if inside else float("nan")


def _wrap(angle: np.ndarray) -> np.ndarray:
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)  # (-pi, pi]


def _reference_from_trajectory(messages: Sequence[Any]) -> Reference | None:
    """The reference rebuilt from the last /reference/trajectory's ``spec_yaml`` (None if the
    bag has none or its spec is not one ``references.make_reference`` knows)."""
    if not messages:
        return None
    try:
        return make_reference(yaml.safe_load(messages[-1].spec_yaml))
    except (ValueError, TypeError, AttributeError, yaml.YAMLError):
        return None


def messages_to_series(messages: dict[str, list[Any]]) -> dict[str, np.ndarray]:
    """Series columns (``series.COLUMNS`` names) from deserialized messages by topic."""
    errors = messages.get(TRACKING_ERROR.name, [])
    if not errors:
        raise BagError(f"bag has no messages on {TRACKING_ERROR.name}")
    t_ns, _ = _timeline(errors)
    # t_s is the reference time: stamps minus the trajectory's start (sim time 0 in the
    # simulator; a robot's wall-clock start), else the stamps as recorded
    trajectories = messages.get(REFERENCE_TRAJECTORY.name, [])
    origin_ns = _stamp_ns(trajectories[-1]) if trajectories else 0
    out: dict[str, np.ndarray] = {"t_s": (t_ns - origin_ns).astype(float) * 1e-9}
    # the true pose: /sim/truth/odom when the simulator publishes driver-like /odom
    out.update(_held(messages.get(SIM_TRUTH_ODOM.name) or messages[ODOM.name], t_ns, {
        "x_m": lambda m: m.pose.pose.position.x,
        "y_m": lambda m: m.pose.pose.position.y,
        "yaw_rad": lambda m: _yaw(m.pose.pose.orientation),
        "v_x_mps": lambda m: m.twist.twist.linear.x,
        "v_y_mps": lambda m: m.twist.twist.linear.y,
        "omega_radps": lambda m: m.twist.twist.angular.z,
    }))
    out.update(_held(errors, t_ns, {
        "e_x_m": lambda m: m.e_x_m,
        "e_y_m": lambda m: m.e_y_m,
        "e_yaw_rad": lambda m: m.e_yaw_rad,
        "e_v_r_mps": lambda m: m.e_v_r_mps,
        "e_v_c_mps": lambda m: m.e_v_c_mps,
        "e_omega_c_radps": lambda m: m.e_omega_c_radps,
        "icr_x_used_m": lambda m: m.icr_x_m,
    }))
    out.update(_held(messages[WHEEL_TORQUES.name], t_ns, {
        "tau_req_L_nm": lambda m: m.left_requested_nm,
        "tau_req_R_nm": lambda m: m.right_requested_nm,
        "tau_L_nm": lambda m: m.left_nm,
        "tau_R_nm": lambda m: m.right_nm,
        "sat_L": lambda m: m.left_saturated,
        "sat_R": lambda m: m.right_saturated,
    }))
    reference = _reference_from_trajectory(messages.get(REFERENCE_TRAJECTORY.name, []))
    if reference is not None:  # exact: the same reference the controller rebuilt and sampled
        sample = reference.sample(out["t_s"])
        out.update({"x_r_m": sample.x_m, "y_r_m": sample.y_m, "yaw_r_rad": sample.yaw_rad,
                    "v_r_mps": sample.v_mps, "omega_r_radps": sample.omega_radps})
        out["e_omega_r_radps"] = out["omega_r_radps"] - out["omega_radps"]
    elif messages.get(REFERENCE_STATE.name):
        out.update(_held(messages[REFERENCE_STATE.name], t_ns, {
            "x_r_m": lambda m: m.x_m,
            "y_r_m": lambda m: m.y_m,
            "yaw_r_rad": lambda m: m.yaw_rad,
            "v_r_mps": lambda m: m.v_mps,
            "omega_r_radps": lambda m: m.omega_radps,
        }))
        out["e_omega_r_radps"] = out["omega_r_radps"] - out["omega_radps"]
    else:  # invert Eq. (16); omega_r is not recoverable from TrackingError
        c, s = np.cos(out["yaw_rad"]), np.sin(out["yaw_rad"])
        out["x_r_m"] = out["x_m"] + c * out["e_x_m"] - s * out["e_y_m"]
        out["y_r_m"] = out["y_m"] + s * out["e_x_m"] + c * out["e_y_m"]
        out["yaw_r_rad"] = _wrap(out["yaw_rad"] + out["e_yaw_rad"])
        out["v_r_mps"] = out["e_v_r_mps"] + out["v_x_mps"]
    if messages.get(SIM_TRUTH_ODOM.name) and "x_r_m" in out:
        # the controller's TrackingError is of its feedback; Eq. (15) of the true pose
        c, s = np.cos(out["yaw_rad"]), np.sin(out["yaw_rad"])
        dx, dy = out["x_r_m"] - out["x_m"], out["y_r_m"] - out["y_m"]
        out["e_x_m"], out["e_y_m"] = c * dx + s * dy, -s * dx + c * dy
        out["e_yaw_rad"] = _wrap(out["yaw_r_rad"] - out["yaw_rad"])
    if messages.get(SIM_TRUTH.name):
        truth: dict[str, Any] = {f"slip_{i + 1}": (lambda m, i=i: m.slip_ratio[i])
                                 for i in range(4)}
        truth.update({
            "icr_x_m": lambda m: m.icr_x_m,
            "icr_y_m": lambda m: m.icr_y_m,
            "wall_contact": lambda m: m.wall_contact,
        })
        out.update(_held(messages[SIM_TRUTH.name], t_ns, truth))
    if messages.get(BRUSH_STATE.name):
        out.update(_held(messages[BRUSH_STATE.name], t_ns, {
            "F_s_n": lambda m: m.normal_force_n,
            "theta_rad": lambda m: m.arm_angle_rad,
        }))
    joints = [m for m in messages.get(JOINT_STATES.name, [])
              if {WHEEL_JOINT_L, WHEEL_JOINT_R} <= set(m.name) and len(m.velocity) == len(m.name)]
    if joints:
        out.update(_held(joints, t_ns, {
            "omega_L_radps": lambda m: m.velocity[list(m.name).index(WHEEL_JOINT_L)],
            "omega_R_radps": lambda m: m.velocity[list(m.name).index(WHEEL_JOINT_R)],
        }))
    for name in RANGER_LAYOUT_NAMES:
        if messages.get(topic := ultrasonic(name).name):
            out.update(_held(messages[topic], t_ns, {f"range_{name}_m": _range}))
    series_mod.validate(out)
    return out


def _path_xy(msg: Any) -> np.ndarray:
    return np.array([[p.pose.position.x, p.pose.position.y] for p in msg.poses], dtype=float)


def _wall_lines(msg: Any) -> tuple[np.ndarray, ...]:
    lines: list[np.ndarray] = []
    for marker in msg.markers:
        pts = np.array([[p.x, p.y] for p in marker.points], dtype=float).reshape(-1, 2)
        if marker.type == _LINE_STRIP and len(pts) >= 2:
            lines.append(pts)
        elif marker.type == _LINE_LIST:
            lines.extend(pts[i:i + 2] for i in range(0, len(pts) - 1, 2))
    return tuple(lines)


def read_bag(path: str | Path, name: str | None = None) -> BagRun:
    """Read the bag at ``path`` into a :class:`BagRun` (series + reference path + duct walls)."""
    path = Path(path)
    messages = read_messages(path, REQUIRED_TOPICS + OPTIONAL_TOPICS)
    path_msgs = messages.get(REFERENCE_PATH.name, [])
    marker_msgs = messages.get(DUCT_MARKERS.name, [])
    return BagRun(
        name=name or path.stem,
        series=messages_to_series(messages),
        reference_path_xy=_path_xy(path_msgs[-1]) if path_msgs else None,
        wall_lines_xy=_wall_lines(marker_msgs[-1]) if marker_msgs else (),
        topics={topic: len(msgs) for topic, msgs in messages.items()},
        horizon_s=_horizon_s(messages.get(REFERENCE_TRAJECTORY.name, [])),
        reference_start=_reference_start(messages.get(REFERENCE_TRAJECTORY.name, [])),
    )


def _reference_start(trajectories: Sequence[Any]) -> str | None:
    """``start`` of the last /reference/trajectory's spec (default origin; None: no spec)."""
    try:
        spec = yaml.safe_load(trajectories[-1].spec_yaml) if trajectories else None
    except yaml.YAMLError:
        return None
    return str(spec.get("start", "origin")) if isinstance(spec, dict) else None


def _horizon_s(trajectories: Sequence[Any]) -> float | None:
    """The reference time of the last sample of the last /reference/trajectory [s]."""
    if not trajectories or not trajectories[-1].samples:
        return None
    last = trajectories[-1]
    horizon = (len(last.samples) - 1) * float(last.sample_period_s)
    return horizon if math.isfinite(horizon) and horizon >= 0.0 else None


def load_run(path: str | Path) -> BagRun:
    """A bag (dir / .mcap / .db3), a run dir holding one bag dir, or an offline run dir
    holding ``timeseries.csv`` (from ``ductbot simulate``) -> :class:`BagRun`."""
    path = Path(path)
    if path.is_dir() and not (path / "metadata.yaml").exists() and not any(path.glob("*.mcap")):
        if (path / "timeseries.csv").is_file():
            return BagRun(name=path.name, series=series_mod.read_csv(path / "timeseries.csv"))
        bags = sorted(p.parent for p in path.glob("*/metadata.yaml"))
        if len(bags) == 1:
            return read_bag(bags[0], name=path.name)
        if len(bags) > 1:
            raise BagError(f"{path}: holds several bags ({', '.join(b.name for b in bags)}); "
                           "name one")
    return read_bag(path)
