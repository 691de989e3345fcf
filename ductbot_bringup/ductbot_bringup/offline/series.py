"""Time-series columns of one run, defined once, and their CSV / npz I/O.

A series is a ``Mapping[str, np.ndarray]`` of equal-length 1-D arrays, one sample per control
period, keyed by the column names below. The names carry their unit as a suffix (``e_y_m``,
``tau_L_nm``); flags (``sat_L``, ``wall_contact``) are 0/1. The offline runner fills every column;
the bag analyser builds the same columns from the ROS topics named in ``Column.topic``. Columns
marked ``truth`` only exist in simulation (a real robot cannot measure them); consumers such as
``metrics.compute_metrics`` must accept a series without them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ductbot_control.ros import topics

Series = Mapping[str, np.ndarray]


@dataclass(frozen=True)
class Column:
    """One time-series column: ``name`` (unit suffix included), meaning, source topic."""

    name: str
    description: str
    topic: str  # where a bag holds it (ductbot_control.ros.topics); "header.stamp" for t_s
    truth: bool = False


COLUMNS: tuple[Column, ...] = (
    Column("t_s", "simulation / stamp time", "header.stamp"),
    # plant state (odometry; the simulator publishes the truth as odometry)
    Column("x_m", "CM position X in odom", topics.ODOM.name),
    Column("y_m", "CM position Y in odom", topics.ODOM.name),
    Column("yaw_rad", "heading (yaw) phi", topics.ODOM.name),
    Column("v_x_mps", "body forward velocity", topics.ODOM.name),
    Column("v_y_mps", "body lateral velocity", topics.ODOM.name),
    Column("omega_radps", "yaw rate", topics.ODOM.name),
    Column("omega_L_radps", "left wheel angular speed", topics.JOINT_STATES.name),
    Column("omega_R_radps", "right wheel angular speed", topics.JOINT_STATES.name),
    # reference sample
    Column("x_r_m", "reference X", topics.REFERENCE_TRAJECTORY.name),
    Column("y_r_m", "reference Y", topics.REFERENCE_TRAJECTORY.name),
    Column("yaw_r_rad", "reference heading phi_r", topics.REFERENCE_TRAJECTORY.name),
    Column("v_r_mps", "reference forward velocity v_r", topics.REFERENCE_TRAJECTORY.name),
    Column("omega_r_radps", "reference yaw rate phi_r_dot", topics.REFERENCE_TRAJECTORY.name),
    # tracking errors, body frame, Eq. (16)
    Column("e_x_m", "longitudinal error e_x", topics.TRACKING_ERROR.name),
    Column("e_y_m", "lateral error e_y", topics.TRACKING_ERROR.name),
    Column("e_yaw_rad", "heading error e_yaw = yaw_r - yaw (wrapped)", topics.TRACKING_ERROR.name),
    # velocity errors: to the reference and to the controller's object velocity v_c
    Column("e_v_r_mps", "v_r - v_x", topics.TRACKING_ERROR.name),
    Column("e_omega_r_radps", "omega_r - omega", topics.ODOM.name),
    Column("e_v_c_mps", "v_c[0] - v_x", topics.TRACKING_ERROR.name),
    Column("e_omega_c_radps", "v_c[1] - omega", topics.TRACKING_ERROR.name),
    # torques
    Column("tau_req_L_nm", "requested left torque", topics.WHEEL_TORQUES.name),
    Column("tau_req_R_nm", "requested right torque", topics.WHEEL_TORQUES.name),
    Column("tau_L_nm", "applied left torque (after saturation)", topics.WHEEL_TORQUES.name),
    Column("tau_R_nm", "applied right torque (after saturation)", topics.WHEEL_TORQUES.name),
    Column("sat_L", "left torque saturated (0/1)", topics.WHEEL_TORQUES.name),
    Column("sat_R", "right torque saturated (0/1)", topics.WHEEL_TORQUES.name),
    # slip and ICR (truth)
    Column("slip_1", "slip ratio wheel 1 (front-left)", topics.SIM_TRUTH.name, truth=True),
    Column("slip_2", "slip ratio wheel 2 (front-right)", topics.SIM_TRUTH.name, truth=True),
    Column("slip_3", "slip ratio wheel 3 (rear-right)", topics.SIM_TRUTH.name, truth=True),
    Column("slip_4", "slip ratio wheel 4 (rear-left)", topics.SIM_TRUTH.name, truth=True),
    Column("icr_x_m", "true ICR_x = -v_y / omega, Eq. (8)", topics.SIM_TRUTH.name, truth=True),
    Column("icr_y_m", "true ICR_y = v_x / omega, Eq. (8)", topics.SIM_TRUTH.name, truth=True),
    Column("icr_x_used_m", "ICR_x used by the controller", topics.TRACKING_ERROR.name),
    # brush (truth) and duct sensing
    Column("F_s_n", "brush normal force F_s, Eq. (13)", topics.BRUSH_STATE.name, truth=True),
    Column("theta_rad", "upper-arm angle theta", topics.BRUSH_STATE.name, truth=True),
    Column("wall_contact", "footprint touches a wall (0/1)", topics.SIM_TRUTH.name, truth=True),
    # driver-like sensing (feedback wheel_odometry / localizer; docs/sensing.md)
    Column("x_est_m", "X of the pose the controller ran on", topics.LOCALIZER_ODOM.name),
    Column("y_est_m", "Y of the pose the controller ran on", topics.LOCALIZER_ODOM.name),
    Column("yaw_est_rad", "heading of the pose the controller ran on",
           topics.LOCALIZER_ODOM.name),
    *(Column(f"range_{name}_m", f"{name} ranger reading (NaN: did not fire; +inf: no echo)",
             topics.ultrasonic(name).name) for name in topics.RANGER_LAYOUT_NAMES),
    Column("y_d_m", "true lateral offset from the duct centre line (left +)",
           topics.SIM_TRUTH_ODOM.name, truth=True),
    Column("y_d_est_m", "localizer's lateral offset y_d", topics.LOCALIZER_ODOM.name),
    Column("std_y_d_m", "localizer's std of y_d", topics.LOCALIZER_ODOM.name),
    Column("localizer_status", "localizer's level (0 OK, 1 WARN, 2 ERROR)",
           topics.DIAGNOSTICS.name),
    Column("lateral_est_error_m", "localizer's map pose error across the duct",
           topics.SIM_TRUTH_ODOM.name, truth=True),
    Column("yaw_est_error_rad", "localizer's heading error (wrapped)",
           topics.SIM_TRUTH_ODOM.name, truth=True),
)

COLUMN_NAMES: tuple[str, ...] = tuple(c.name for c in COLUMNS)
TRUTH_COLUMNS: frozenset[str] = frozenset(c.name for c in COLUMNS if c.truth)


def validate(series: Series) -> int:
    """Check that ``series`` has ``t_s``, only known columns, all 1-D and equal length.

    Returns the number of samples. Raises ValueError naming the offending column.
    """
    if "t_s" not in series:
        raise ValueError("series: missing column 't_s'")
    n = np.shape(series["t_s"])[0] if np.ndim(series["t_s"]) == 1 else -1
    for name, values in series.items():
        if name not in COLUMN_NAMES:
            raise ValueError(f"series: unknown column {name!r}")
        if np.ndim(values) != 1 or len(values) != n:
            raise ValueError(
                f"series: column {name!r} has shape {np.shape(values)}, expected ({n},)"
            )
    return n


def _ordered(series: Series) -> list[str]:
    return [name for name in COLUMN_NAMES if name in series]


def write_csv(series: Series, path: str | Path) -> Path:
    """Write ``series`` as CSV: one header row of column names (units in the names)."""
    validate(series)
    names = _ordered(series)
    path = Path(path)
    data = np.column_stack([np.asarray(series[n], dtype=float) for n in names])
    np.savetxt(path, data, fmt="%.17g", delimiter=",", header=",".join(names), comments="")
    return path


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Read a CSV written by :func:`write_csv` back into a series of float arrays."""
    path = Path(path)
    with path.open() as fh:
        names = fh.readline().strip().split(",")
    if names == [""]:
        raise ValueError(f"{path}: empty time-series file")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2).reshape(-1, len(names))
    series = {name: data[:, i].copy() for i, name in enumerate(names)}
    validate(series)
    return series


def write_npz(series: Series, path: str | Path) -> Path:
    """Write ``series`` as a compressed ``.npz`` (one array per column)."""
    validate(series)
    path = Path(path)
    arrays = {n: np.asarray(series[n], dtype=float) for n in _ordered(series)}
    np.savez_compressed(path, allow_pickle=False, **arrays)
    return path


def read_npz(path: str | Path) -> dict[str, np.ndarray]:
    """Read a series written by :func:`write_npz`."""
    with np.load(Path(path)) as npz:
        series = {name: npz[name] for name in npz.files}
    validate(series)
    return series
