"""``ductbot run`` next to a real driver: which domain, waiting for the driver, losing it.

ROS-free. The bringup (graph/bringup.py) calls these:

- :func:`resolve_domain`: ``--domain-id``, else an exported ``ROS_DOMAIN_ID``, else a free one
  leased machine-wide (``None`` here); :func:`announce_domain` prints it with the exact lines
  to join it and writes ``RUN/ros_domain.yaml``;
- :func:`driver_present` / :func:`waiting_line`: the driver is there once /odom has a
  publisher and /wheel_torques a subscriber besides the recorder;
- :class:`OdometryWatch`: the supervisor's own view of /odom; silence for longer than the
  controller's ``odom_timeout_s`` (driver dead or silent) ends the run with the cause.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ductbot_bringup.graph.network import LOCAL, NetworkChoice
from ductbot_bringup.graph.processes import check_domain_id

LOCAL_NETWORK = NetworkChoice("local", LOCAL, "")

def resolve_domain(cli_domain_id: int | None, environ: Mapping[str, str]) -> tuple[int | None, str]:
    """(domain id or None for a leased one, where it came from). Bad values: ValueError."""
    if cli_domain_id is not None:
        domain_id, source = cli_domain_id, "--domain-id"
    else:
        text = environ.get("ROS_DOMAIN_ID", "").strip()
        if not text:
            return None, "leased (a free one on this machine)"
        try:
            domain_id = int(text)
        except ValueError:
            raise ValueError(f"ROS_DOMAIN_ID must be an integer, got {text!r}") from None
        source = "$ROS_DOMAIN_ID"
    try:
        check_domain_id(domain_id)
    except ValueError as exc:
        raise ValueError(f"{exc} ({source})") from None
    return domain_id, source


def announce_domain(domain_id: int, source: str, directory: Path,
                    network: NetworkChoice = LOCAL_NETWORK) -> str:
    """Writes ``directory/ros_domain.yaml``; returns the lines the bringup prints at start."""
    record = {"ros_domain_id": domain_id, "source": source,
              "ros_automatic_discovery_range": network.discovery_range,
              "network": network.network}
    (directory / "ros_domain.yaml").write_text(yaml.safe_dump(record, sort_keys=False))
    return (f"ductbot run: ROS domain {domain_id} ({source}), {network.describe()}; "
            "to join it from another shell:\n"
            f"    export ROS_DOMAIN_ID={domain_id} "
            f"ROS_AUTOMATIC_DISCOVERY_RANGE={network.discovery_range}")


def waiting_line(domain_id: int, timeout_s: float) -> str:
    return (f"waiting for a driver: /odom publisher and /wheel_torques subscriber on domain "
            f"{domain_id} (up to {timeout_s:g} s)")


def driver_present(odom_publishers: int, torque_subscribers: int, recording: bool) -> bool:
    """A driver publishes /odom and subscribes /wheel_torques (as the recorder also does)."""
    return odom_publishers >= 1 and torque_subscribers >= 1 + (1 if recording else 0)


def no_driver_message(domain_id: int, timeout_s: float, odom_publishers: int,
                      torque_subscribers: int, recording: bool) -> str:
    missing = []
    if odom_publishers < 1:
        missing.append("no /odom publisher")
    if torque_subscribers < 1 + (1 if recording else 0):
        missing.append("no /wheel_torques subscriber")
    return (f"no driver on domain {domain_id} within {timeout_s:g} s ({', '.join(missing)}); "
            "start it with ROS_DOMAIN_ID set to this domain")


def odom_timeout_s(controller_params: Mapping[str, Any], defaults: Mapping[str, Any]) -> float:
    """The controller's odom_timeout_s: its params file's value, else its config default."""
    source = controller_params if "odom_timeout_s" in controller_params else defaults
    value = float(source["odom_timeout_s"])
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"tracking_controller odom_timeout_s must be > 0, got {value!r}")
    return value


@dataclass
class OdometryWatch:
    """Odometry silence as the supervisor sees it (wall seconds, monotonic).

    The first sample may take ``first_timeout_s`` (the subscription is matched after the
    driver was discovered); after that, silence beyond ``odom_timeout_s`` is a lost driver.
    """

    odom_timeout_s: float
    first_timeout_s: float
    started_s: float
    last_s: float | None = None
    samples: int = 0

    def received(self, now_s: float) -> None:
        self.last_s, self.samples = now_s, self.samples + 1

    def lost(self, now_s: float) -> str | None:
        """The cause if the driver counts as lost at ``now_s``, else None."""
        if self.last_s is None:
            if now_s - self.started_s > self.first_timeout_s:
                return (f"driver lost: no /odom within {self.first_timeout_s:g} s of the "
                        "start (driver silent)")
            return None
        silence = now_s - self.last_s
        if silence <= self.odom_timeout_s:
            return None
        return (f"driver lost: no /odom for {silence:.2f} s (odom_timeout_s "
                f"{self.odom_timeout_s:g}) at {self.last_s - self.started_s:.1f} s into the "
                f"run, after {self.samples} samples (driver dead or silent)")


def at_robot(params: dict[str, dict[str, Any]]) -> bool:
    """The reference is anchored at the robot by the controller (``start: at_robot``)."""
    spec = yaml.safe_load(params["reference_publisher"]["spec_yaml"])
    return isinstance(spec, dict) and spec.get("start") == "at_robot"
