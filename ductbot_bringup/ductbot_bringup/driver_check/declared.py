"""The limits a driver declares: its ROS parameters, read through its parameter services.

``check-driver`` asks the node that publishes the odometry topic (exactly one; several or none:
nothing declared) for ``tau_max_nm`` (or the simulator's ``platform.tau_max_nm``),
``command_timeout_s`` and the encoder resolution ``ticks_per_rev`` (or the simulator's
``encoder.ticks_per_rev``; compared with a robot file's only) with
``rcl_interfaces/srv/GetParameters``. A value counts only if it is
a finite double > 0 (a driver's answer is input like any other); a driver without parameter
services, or without these parameters, declares nothing and the contract's values apply.
"""

from __future__ import annotations

import math
import time
from typing import Any

# what check-driver needs -> the parameter names that may declare it, first found wins
LIMIT_PARAMETERS = {"tau_max_nm": ("tau_max_nm", "platform.tau_max_nm"),
                    "command_timeout_s": ("command_timeout_s",),
                    "ticks_per_rev": ("ticks_per_rev", "encoder.ticks_per_rev")}


def driver_node_name(node: Any, odom_topic: str) -> str | None:
    """The fully qualified name of the one node publishing ``odom_topic`` (None: not one)."""
    infos = node.get_publishers_info_by_topic(odom_topic)
    if len(infos) != 1 or "_UNKNOWN_" in infos[0].node_name + infos[0].node_namespace:
        return None  # several, none, or its node's name not discovered yet
    namespace = infos[0].node_namespace.rstrip("/")
    return f"{namespace}/{infos[0].node_name}"


def usable(values: dict[str, Any]) -> dict[str, float]:
    """``{limit: value}`` of :data:`LIMIT_PARAMETERS` from ``{parameter: value}``, keeping
    finite doubles > 0 only."""
    out: dict[str, float] = {}
    for limit, names in LIMIT_PARAMETERS.items():
        for name in names:
            value = values.get(name)
            if isinstance(value, float) and math.isfinite(value) and value > 0.0:
                out[limit] = value
                break
    return out


def declared_limits(node: Any, executor: Any, driver: str, timeout_s: float
                    ) -> dict[str, float]:
    """The limits ``driver`` declares (see the module doc); {} if it answers nothing usable
    within ``timeout_s``."""
    from rcl_interfaces.msg import ParameterType
    from rcl_interfaces.srv import GetParameters

    client = node.create_client(GetParameters, f"{driver}/get_parameters")
    values: dict[str, Any] = {}
    try:
        deadline = time.monotonic() + timeout_s
        while not client.service_is_ready():  # spinning: the odometry keeps being taken
            if time.monotonic() > deadline:
                return {}
            executor.spin_once(timeout_sec=0.05)
        # one name per request: rclpy answers nothing at all if one of them is not declared
        for name in (n for group in LIMIT_PARAMETERS.values() for n in group):
            future = client.call_async(GetParameters.Request(names=[name]))
            while not future.done() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            result = future.result() if future.done() else None
            if result is not None and len(result.values) == 1 and \
                    result.values[0].type == ParameterType.PARAMETER_DOUBLE:
                values[name] = result.values[0].double_value
        return usable(values)
    finally:
        node.destroy_client(client)
