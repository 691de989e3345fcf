"""SROS2 access-control policies from the topic contract (docs/security.md). ROS-free.

One policy file per process (enclave ``/ductbot/<node>``) in the SROS2 policy format (version
0.2.0: ``policy/enclaves/enclave/profiles/profile`` with ``topics publish|subscribe="ALLOW"``
and ``services reply|request="ALLOW"``), written from
:data:`ductbot_control.ros.graph_contract.NODES`: a node may publish exactly the topics the
contract gives it, subscribe exactly those it reads, plus what every rclpy node needs
(``/rosout``, ``/parameter_events``, its own parameter and type-description services).
``ros2 security create_permission KEYSTORE /ductbot/<node> <node>.policy.xml`` turns each into
the signed DDS permissions on an install with DDS-Security; the PyPI wheels have none.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable
from pathlib import Path

from ductbot_control.ros.graph_contract import NODES, NodeContract

POLICY_VERSION = "0.2.0"
NODE_PUBLISHES = ("/rosout", "/parameter_events")
NODE_SUBSCRIBES = ("/parameter_events",)
NODE_SERVICES = ("~/describe_parameters", "~/get_parameter_types", "~/get_parameters",
                 "~/list_parameters", "~/set_parameters", "~/set_parameters_atomically",
                 "~/get_type_description")


def _rule(profile: ET.Element, tag: str, item: str, mode: str, names: Iterable[str]) -> None:
    names = sorted(set(names))
    if names:
        rule = ET.SubElement(profile, tag, {mode: "ALLOW"})
        for name in names:
            ET.SubElement(rule, item).text = name


def policy(enclave: str, nodes: Iterable[NodeContract]) -> ET.Element:
    """The policy of one enclave: one profile per node of the process."""
    root = ET.Element("policy", {"version": POLICY_VERSION})
    profiles = ET.SubElement(ET.SubElement(ET.SubElement(root, "enclaves"), "enclave",
                                           {"path": enclave}), "profiles")
    for node in nodes:
        profile = ET.SubElement(profiles, "profile", {"ns": "/", "node": node.name})
        _rule(profile, "topics", "topic", "publish", (*node.publishes, *NODE_PUBLISHES))
        _rule(profile, "topics", "topic", "subscribe", (*node.subscribes, *NODE_SUBSCRIBES))
        _rule(profile, "services", "service", "reply", NODE_SERVICES)
    ET.indent(root)
    return root


def enclaves(nodes: Iterable[NodeContract] = NODES) -> dict[str, list[NodeContract]]:
    """Nodes by enclave, in contract order."""
    by_enclave: dict[str, list[NodeContract]] = {}
    for node in nodes:
        by_enclave.setdefault(node.enclave, []).append(node)
    return by_enclave


def write_policies(directory: Path) -> list[Path]:
    """Writes ``<directory>/<process>.policy.xml`` for every enclave; refuses (ValueError) a
    directory that is a file or not empty."""
    if directory.exists() and (not directory.is_dir() or any(directory.iterdir())):
        raise ValueError(f"output directory {directory} exists and is not an empty directory")
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for enclave, nodes in enclaves().items():
        path = directory / f"{enclave.rsplit('/', 1)[-1]}.policy.xml"
        text = ET.tostring(policy(enclave, nodes), encoding="unicode")
        path.write_text(f'<?xml version="1.0" encoding="UTF-8"?>\n{text}\n', encoding="utf-8")
        paths.append(path)
    return paths
