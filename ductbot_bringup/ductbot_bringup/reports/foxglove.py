"""A Foxglove layout for a ductbot bag: ``foxglove-layout.json`` written next to the bag. ROS-free.

``layout(tau_max_nm)`` builds the layout as Foxglove's layout JSON holds it (an exported layout:
``configById`` maps panel ids ``"<Type>!<id>"`` to panel configs, ``layout`` is the mosaic tree
of ``{"first", "second", "direction", "splitPercentage"}`` splits with panel ids as leaves, plus
``globalVariables``, ``userNodes`` and ``playbackConfig``):

- a 3D panel in the ``odom`` frame (``followTf``; the simulator publishes no TF, every pose is
  in ``odom``, so nothing needs a transform) showing the odometry, the reference path and the
  duct markers;
- plot panels of the tracking errors (e_x, e_y, e_yaw), the wheel torques applied and requested
  with the y axis pinned to +-T_max (the Plot panel draws no constant line: the limit is the
  plot's edge, and its title says so), and the two ultrasonic ranges.

Every topic name comes from ``ductbot_control.ros.topics`` (the one topic contract) and every
field from the message definitions, so the layout cannot drift from what the bag holds
(tested). The plots use the messages' header stamps as time, as the report does.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ductbot_control.ros.topics import (
    DUCT_MARKERS,
    ODOM,
    REFERENCE_PATH,
    TRACKING_ERROR,
    ULTRASONIC_LEFT,
    ULTRASONIC_RIGHT,
    WHEEL_TORQUES,
)

LAYOUT_FILE = "foxglove-layout.json"
FIXED_FRAME = "odom"
THREE_D = "3D!ductbot"
PLOT_ERRORS, PLOT_TORQUES, PLOT_RANGES = "Plot!errors", "Plot!torques", "Plot!ranges"


def _series(topic: str, field: str, label: str, color: str) -> dict[str, Any]:
    return {"value": f"{topic}.{field}", "enabled": True, "timestampMethod": "headerStamp",
            "label": label, "color": color}


def _plot(title: str, paths: list[dict[str, Any]], **bounds: float) -> dict[str, Any]:
    config: dict[str, Any] = {
        "foxglovePanelTitle": title, "paths": paths, "showXAxisLabels": True,
        "showYAxisLabels": True, "showLegend": True, "legendDisplay": "floating",
        "showPlotValuesInLegend": True, "isSynced": True, "xAxisVal": "timestamp",
    }
    config.update(bounds)
    return config


def _three_d() -> dict[str, Any]:
    return {
        "followTf": FIXED_FRAME,
        "followMode": "follow-none",
        "scene": {"enableStats": False},
        "cameraState": {"perspective": False, "distance": 4.0, "phi": 0.0, "thetaOffset": 0.0,
                        "target": [0.75, 0.0, 0.0], "targetOffset": [0.0, 0.0, 0.0],
                        "targetOrientation": [0.0, 0.0, 0.0, 1.0], "fovy": 45.0, "near": 0.01,
                        "far": 1000.0},
        "topics": {
            ODOM.name: {"visible": True},
            REFERENCE_PATH.name: {"visible": True},
            DUCT_MARKERS.name: {"visible": True},
        },
        "layers": {"grid": {"visible": True, "layerId": "foxglove.Grid", "instanceId": "grid",
                            "frameId": FIXED_FRAME,
                            "size": 10, "divisions": 100, "lineWidth": 1, "color": "#24802480",
                            "position": [0, 0, 0], "rotation": [0, 0, 0]}},
    }


def layout(tau_max_nm: float) -> dict[str, Any]:
    """The layout (module docstring); ``tau_max_nm``: the torque limit the torque plot spans."""
    e, w = TRACKING_ERROR.name, WHEEL_TORQUES.name
    return {
        "configById": {
            THREE_D: _three_d(),
            PLOT_ERRORS: _plot("tracking errors e_x, e_y [m], e_yaw [rad]", [
                _series(e, "e_x_m", "e_x [m]", "#1f77b4"),
                _series(e, "e_y_m", "e_y [m]", "#ff7f0e"),
                _series(e, "e_yaw_rad", "e_yaw [rad]", "#2ca02c")]),
            PLOT_TORQUES: _plot(f"wheel torques [N m]; plot edges = +-T_max = {tau_max_nm:g} N m",
                                [_series(w, "left_nm", "tau_L applied", "#1f77b4"),
                                 _series(w, "right_nm", "tau_R applied", "#ff7f0e"),
                                 _series(w, "left_requested_nm", "tau_L requested", "#aec7e8"),
                                 _series(w, "right_requested_nm", "tau_R requested", "#ffbb78")],
                                minYValue=-tau_max_nm, maxYValue=tau_max_nm),
            PLOT_RANGES: _plot("ultrasonic ranges [m]", [
                _series(ULTRASONIC_LEFT.name, "range", "left", "#2ca02c"),
                _series(ULTRASONIC_RIGHT.name, "range", "right", "#d62728")]),
        },
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": {
            "direction": "row", "splitPercentage": 55,
            "first": THREE_D,
            "second": {
                "direction": "column", "splitPercentage": 40, "first": PLOT_ERRORS,
                "second": {"direction": "column", "splitPercentage": 55,
                           "first": PLOT_TORQUES, "second": PLOT_RANGES},
            },
        },
    }


def layout_topics(data: dict[str, Any]) -> set[str]:
    """Every topic a layout names (3D topics and the topic part of each plot path)."""
    topics: set[str] = set()
    for config in data["configById"].values():
        topics.update(config.get("topics", {}))
        topics.update(p["value"].split(".", 1)[0] for p in config.get("paths", []))
    return topics


def layout_directory(source: str | Path) -> Path | None:
    """Where the layout of the bag given as ``source`` goes: the directory holding the bag
    (the run directory of ``ductbot run``); None for an offline run (no bag)."""
    path = Path(source)
    if path.is_file():
        bag_dir = path.parent if (path.parent / "metadata.yaml").is_file() else None
        return bag_dir.parent if bag_dir is not None else path.parent
    if (path / "metadata.yaml").is_file() or any(path.glob("*.mcap")):
        return path.parent
    return path if any(path.glob("*/metadata.yaml")) else None


def write_layout(directory: str | Path, tau_max_nm: float) -> Path:
    """Write ``directory/foxglove-layout.json``; return its path."""
    path = Path(directory) / LAYOUT_FILE
    path.write_text(json.dumps(layout(tau_max_nm), indent=2) + "\n")
    return path
