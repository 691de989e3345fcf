"""How far the run's DDS discovery reaches, decided before anything starts (docs/security.md).

ROS-free. ``ductbot run`` keeps discovery on this computer (LOCALHOST) unless it is told the
network may be reached: an environment asking for more (``ROS_AUTOMATIC_DISCOVERY_RANGE`` =
SUBNET or SYSTEM_DEFAULT, or ``ROS_STATIC_PEERS``) is refused without ``--network trusted``
(a network you control: a dedicated robot network, a VPN) or ``--network secured`` (SROS2
enforced: ``ROS_SECURITY_ENABLE=true``, ``ROS_SECURITY_STRATEGY=Enforce`` and a keystore,
which the PyPI wheels cannot honour). The choice is printed with the domain at start; with
``secured`` every process starts in its own enclave (:meth:`NetworkChoice.ros_args`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from ductbot_control.ros.graph_contract import enclave_of

NETWORKS = ("trusted", "secured")
LOCAL = "LOCALHOST"
BEYOND_LOCAL = ("SUBNET", "SYSTEM_DEFAULT")


@dataclass(frozen=True)
class NetworkChoice:
    network: str          # "local", or the --network given: "trusted" | "secured"
    discovery_range: str  # what every node of the graph gets: LOCALHOST, SUBNET, SYSTEM_DEFAULT
    static_peers: str     # ROS_STATIC_PEERS passed on (only with --network)

    def ros_args(self, process: str) -> list[str]:
        """The ros-args that put ``process`` (a node executable, ``recorder`` or the bringup's
        own ``ductbot_bringup``) in its SROS2 enclave ``/ductbot/<process>``, the names the
        generated policies use (graph/permissions.py): ``--enclave ...`` with
        ``--network secured``, none otherwise."""
        return ["--enclave", enclave_of(process)] if self.network == "secured" else []

    def describe(self) -> str:
        """The clause printed after the domain at start."""
        if self.network == "local":
            return f"discovery {self.discovery_range} (processes on this computer only)"
        peers = f", static peers {self.static_peers}" if self.static_peers else ""
        return (f"discovery {self.discovery_range}{peers} (--network {self.network}: every "
                "host that reaches this network can join the domain)")


def choose_network(option: str | None, environ: Mapping[str, str]) -> NetworkChoice:
    """The discovery of the run from ``--network`` (None: not given) and the environment;
    ValueError (exit 2) for a reach beyond this computer that was not asked for."""
    requested = environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").strip().upper() or LOCAL
    if requested not in (LOCAL, *BEYOND_LOCAL):
        raise ValueError(f"ROS_AUTOMATIC_DISCOVERY_RANGE must be LOCALHOST, SUBNET or "
                         f"SYSTEM_DEFAULT for a run, got {requested!r}")
    peers = environ.get("ROS_STATIC_PEERS", "").strip()
    if option is None:
        if requested != LOCAL or peers:
            reach = f"ROS_AUTOMATIC_DISCOVERY_RANGE={requested}" if requested != LOCAL else (
                f"ROS_STATIC_PEERS={peers}")
            raise ValueError(f"{reach} reaches beyond this computer: pass --network trusted "
                             "(a network you control) or --network secured (SROS2 enforced), "
                             "or unset it for LOCALHOST (docs/security.md)")
        return NetworkChoice("local", LOCAL, "")
    if option not in NETWORKS:
        raise ValueError(f"--network must be one of {NETWORKS}, got {option!r}")
    if option == "secured":
        check_secured(environ)
    return NetworkChoice(option, requested if requested != LOCAL else "SUBNET", peers)


def check_secured(environ: Mapping[str, str]) -> None:
    """``--network secured`` needs SROS2 enforced by the environment (the nodes then start
    only with their enclaves' permissions; a middleware without DDS-Security fails them)."""
    missing = [f"{k}={v}" for k, v in (("ROS_SECURITY_ENABLE", "true"),
                                        ("ROS_SECURITY_STRATEGY", "Enforce"))
               if environ.get(k, "") != v]
    keystore = environ.get("ROS_SECURITY_KEYSTORE", "")
    if not keystore or not Path(keystore).is_dir():
        missing.append("ROS_SECURITY_KEYSTORE=<an existing keystore directory>")
    if missing:
        raise ValueError(f"--network secured needs {', '.join(missing)} (SROS2; not "
                         "possible with the PyPI wheels, docs/security.md)")
