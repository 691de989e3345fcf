"""Synthetic ductbot bags with known contents, written with rosbags (no ROS needed).

``write_bag(path, series, ...)`` writes the topics a ductbot run records, with every field the
analyser reads taken from ``series`` columns, so a test knows exactly what the bag must yield.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import (
    Nodetype,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
)
from rosbags.interfaces import QosTime as _QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

ROOT = Path(__file__).resolve().parents[2]
MSG_DIR = ROOT / "ductbot_msgs" / "msg"

_BASE_DEFAULTS = {"string": "", "bool": False}
WHEEL_JOINTS = ("wheel_front_left_joint", "wheel_front_right_joint", "wheel_rear_right_joint",
                "wheel_rear_left_joint")  # as platform_sim names them


def typestore() -> Any:
    """Jazzy typestore with ductbot_msgs registered from the source .msg files."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    for msg in sorted(MSG_DIR.glob("*.msg")):
        types.update(get_types_from_msg(msg.read_text(), f"ductbot_msgs/msg/{msg.stem}"))
    store.register(types)
    return store


def make(store: Any, typename: str, **values: Any) -> Any:
    """An instance of ``typename`` with defaults (0, '', False, empty) and ``values`` set."""
    cls = store.types[typename]
    kwargs: dict[str, Any] = {}
    for name, (nodetype, spec) in store.fielddefs[typename][1]:
        if name in values:
            kwargs[name] = values[name]
        elif nodetype == Nodetype.BASE:
            kwargs[name] = _BASE_DEFAULTS.get(spec[0], 0)
        elif nodetype == Nodetype.NAME:
            kwargs[name] = make(store, spec)
        elif nodetype == Nodetype.ARRAY:
            (inner, count) = spec
            kwargs[name] = (np.zeros(count) if inner[0] == Nodetype.BASE
                            else [make(store, inner[1]) for _ in range(count)])
        else:
            inner = spec[0]
            kwargs[name] = np.zeros(0) if inner[0] == Nodetype.BASE and inner[1][0] not in (
                "string", "bool") else []
    return cls(**kwargs)


def header(store: Any, t_ns: int, frame: str = "base_link") -> Any:
    stamp = make(store, "builtin_interfaces/msg/Time", sec=t_ns // 1_000_000_000,
                 nanosec=t_ns % 1_000_000_000)
    return make(store, "std_msgs/msg/Header", stamp=stamp, frame_id=frame)


def reliable(durability: QosDurability = QosDurability.VOLATILE, depth: int = 100) -> Qos:
    zero = _QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, depth, QosReliability.RELIABLE, durability, zero, zero,
               QosLiveliness.AUTOMATIC, zero, False)


def odom(store: Any, t_ns: int, row: Mapping[str, float]) -> Any:
    yaw = row["yaw_rad"]
    q = make(store, "geometry_msgs/msg/Quaternion", z=np.sin(yaw / 2), w=np.cos(yaw / 2))
    p = make(store, "geometry_msgs/msg/Point", x=row["x_m"], y=row["y_m"])
    pose = make(store, "geometry_msgs/msg/Pose", position=p, orientation=q)
    twist = make(store, "geometry_msgs/msg/Twist",
                 linear=make(store, "geometry_msgs/msg/Vector3", x=row["v_x_mps"],
                             y=row["v_y_mps"]),
                 angular=make(store, "geometry_msgs/msg/Vector3", z=row["omega_radps"]))
    return make(store, "nav_msgs/msg/Odometry", header=header(store, t_ns, "odom"),
                child_frame_id="base_link",
                pose=make(store, "geometry_msgs/msg/PoseWithCovariance", pose=pose,
                          covariance=np.zeros(36)),
                twist=make(store, "geometry_msgs/msg/TwistWithCovariance", twist=twist,
                           covariance=np.zeros(36)))


def _messages(store: Any, topic: str, t_ns: int, row: Mapping[str, float]) -> Any:
    h = header(store, t_ns)
    if topic == "/odom":
        return odom(store, t_ns, row)
    if topic == "/controller/tracking_error":
        return make(store, "ductbot_msgs/msg/TrackingError", header=h, e_x_m=row["e_x_m"],
                    e_y_m=row["e_y_m"], e_yaw_rad=row["e_yaw_rad"],
                    e_v_r_mps=row["e_v_r_mps"], e_v_c_mps=row["e_v_c_mps"],
                    e_omega_c_radps=row["e_omega_c_radps"],
                    icr_x_m=row["icr_x_used_m"], controller="pd_backstepping",
                    saturated=bool(row["sat_L"] or row["sat_R"]))
    if topic == "/wheel_torques":
        return make(store, "ductbot_msgs/msg/WheelTorques", header=h, left_nm=row["tau_L_nm"],
                    right_nm=row["tau_R_nm"], left_requested_nm=row["tau_req_L_nm"],
                    right_requested_nm=row["tau_req_R_nm"], left_saturated=bool(row["sat_L"]),
                    right_saturated=bool(row["sat_R"]))
    if topic == "/reference/state":
        return make(store, "ductbot_msgs/msg/ReferenceState", header=header(store, t_ns, "odom"),
                    x_m=row["x_r_m"], y_m=row["y_r_m"], yaw_rad=row["yaw_r_rad"],
                    v_mps=row["v_r_mps"], omega_radps=row["omega_r_radps"])
    if topic == "/sim/truth":
        return make(store, "ductbot_msgs/msg/PlantTruth", header=h, v_x_mps=row["v_x_mps"],
                    v_y_mps=row["v_y_mps"], omega_radps=row["omega_radps"],
                    slip_ratio=np.array([row[f"slip_{i}"] for i in range(1, 5)]),
                    icr_x_m=row["icr_x_m"], icr_y_m=row["icr_y_m"],
                    wall_contact=bool(row["wall_contact"]))
    if topic == "/brush/state":
        return make(store, "ductbot_msgs/msg/BrushState", header=h, arm_angle_rad=row["theta_rad"],
                    normal_force_n=row["F_s_n"], wheel_vertical_load_change_n=np.zeros(4),
                    wheel_lateral_load_n=np.zeros(4))
    if topic == "/joint_states":
        left, right = row["omega_L_radps"], row["omega_R_radps"]
        return make(store, "sensor_msgs/msg/JointState", header=h, name=list(WHEEL_JOINTS),
                    position=np.zeros(4), velocity=np.array([left, right, right, left]),
                    effort=np.zeros(0))
    side = topic.rsplit("/", 1)[1]  # /ultrasonic/<name>
    return make(store, "sensor_msgs/msg/Range", header=h, min_range=0.02, max_range=4.0,
                range=row[f"range_{side}_m"], field_of_view=0.5)


TOPIC_TYPES = {
    "/odom": "nav_msgs/msg/Odometry",
    "/controller/tracking_error": "ductbot_msgs/msg/TrackingError",
    "/wheel_torques": "ductbot_msgs/msg/WheelTorques",
    "/reference/state": "ductbot_msgs/msg/ReferenceState",
    "/sim/truth": "ductbot_msgs/msg/PlantTruth",
    "/brush/state": "ductbot_msgs/msg/BrushState",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/ultrasonic/left": "sensor_msgs/msg/Range",
    "/ultrasonic/right": "sensor_msgs/msg/Range",
}
ALL_TOPICS = tuple(TOPIC_TYPES)
REQUIRED = ("/odom", "/controller/tracking_error", "/wheel_torques")


def synthetic_series(n: int = 200, dt_s: float = 0.1) -> dict[str, np.ndarray]:
    """A run with known columns: sine errors, constant offsets, every 4th sample saturated."""
    t = 1.0 + dt_s * np.arange(n)  # stamps start at 1 s
    k = np.arange(n)
    out = {
        "t_s": t,
        "x_m": 0.05 * (t - 1.0), "y_m": 0.2 * np.sin(t / 10.0), "yaw_rad": 0.3 * np.sin(t / 7.0),
        "v_x_mps": np.full(n, 0.05), "v_y_mps": np.full(n, -0.001), "omega_radps": 0.01 * np.cos(t),
        "x_r_m": 0.05 * (t - 1.0) + 0.01, "y_r_m": 0.2 * np.sin(t / 10.0) + 0.002,
        "yaw_r_rad": 0.3 * np.sin(t / 7.0) + 0.01, "v_r_mps": np.full(n, 0.05),
        "omega_r_radps": 0.01 * np.cos(t) + 0.002,
        "e_x_m": 0.01 * np.sin(t), "e_y_m": np.full(n, 0.02), "e_yaw_rad": np.full(n, -0.03),
        "e_v_r_mps": np.full(n, 0.004), "e_v_c_mps": np.full(n, 0.003),
        "e_omega_c_radps": np.full(n, 0.005), "icr_x_used_m": np.full(n, 0.01),
        "tau_req_L_nm": np.where(k % 4 == 0, 1.2, 0.4), "tau_req_R_nm": np.full(n, -0.3),
        "sat_L": (k % 4 == 0).astype(float), "sat_R": np.zeros(n),
        "slip_1": 0.1 * np.sin(t), "slip_2": np.full(n, 0.05), "slip_3": np.full(n, -0.2),
        "slip_4": np.zeros(n), "icr_x_m": 0.02 + 0.01 * np.sin(t), "icr_y_m": np.full(n, 3.0),
        "wall_contact": (k >= n - 10).astype(float),
        "F_s_n": 40.0 + np.sin(t), "theta_rad": 0.5 * np.sin(2 * np.pi * t / 2.0),
        "omega_L_radps": 1.0 + 0.1 * np.sin(t), "omega_R_radps": np.full(n, 1.05),
        "range_left_m": np.where(k % 10 == 5, np.nan, 0.12), "range_right_m": np.full(n, 0.15),
    }
    out["tau_L_nm"] = np.clip(out["tau_req_L_nm"], -0.95, 0.95)
    out["tau_R_nm"] = out["tau_req_R_nm"]
    out["e_omega_r_radps"] = out["omega_r_radps"] - out["omega_radps"]
    return out


def write_bag(path: Path, series: Mapping[str, np.ndarray], topics: Iterable[str] = ALL_TOPICS,
              storage: StoragePlugin = StoragePlugin.MCAP,
              every: Mapping[str, int] | None = None,
              trajectory: tuple[int, str] | None = None) -> Path:
    """Write ``series`` as a rosbag2 bag at ``path`` on ``topics``; log time = stamp.

    ``every[topic] = k`` writes that topic only on rows k-1, 2k-1, ... (a slower publisher
    that starts late). ``trajectory = (start_ns, spec_yaml)`` adds one /reference/trajectory
    (no samples) with that header stamp (the reference's t = 0) and spec.
    """
    every = every or {}
    store = typestore()
    topics = list(topics)
    t_ns = np.round(np.asarray(series["t_s"]) * 1e9).astype(np.int64)
    with Writer(path, version=9, storage_plugin=storage) as writer:
        conns = {t: writer.add_connection(t, TOPIC_TYPES[t], typestore=store,
                                          offered_qos_profiles=[reliable()]) for t in topics}
        if trajectory is not None:
            start_ns, spec_yaml = trajectory
            kind = "ductbot_msgs/msg/ReferenceTrajectory"
            latched = reliable(QosDurability.TRANSIENT_LOCAL, 1)
            conn = writer.add_connection("/reference/trajectory", kind, typestore=store,
                                         offered_qos_profiles=[latched])
            msg = make(store, kind, header=header(store, start_ns, "odom"), kind="line",
                       spec_yaml=spec_yaml, sample_period_s=0.1, samples=[])
            writer.write(conn, int(t_ns[0]), bytes(store.serialize_cdr(msg, kind)))
        for i, stamp in enumerate(t_ns):
            row = {k: float(v[i]) for k, v in series.items()}
            for topic in topics:
                if (i + 1) % every.get(topic, 1):
                    continue
                msg = _messages(store, topic, int(stamp), row)
                writer.write(conns[topic], int(stamp),
                             bytes(store.serialize_cdr(msg, TOPIC_TYPES[topic])))
    return path


def damage_middle(mcap: Path, seed: int, blocks: int = 20, size_b: int = 64) -> None:
    """Overwrite ``blocks`` random ``size_b``-byte blocks in the middle of ``mcap`` (the first
    and last 1000 bytes, header and footer, intact): a damaged but openable bag."""
    data = bytearray(mcap.read_bytes())
    rng = np.random.default_rng(seed)
    for _ in range(blocks):
        offset = int(rng.integers(1000, len(data) - 1000))
        data[offset:offset + size_b] = rng.bytes(size_b)
    mcap.write_bytes(bytes(data))
