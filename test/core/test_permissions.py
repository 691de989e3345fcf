"""SROS2 policies from the topic contract (ductbot_bringup.graph.permissions), without ROS.

The generated files are compared with docs/interfaces.md's topic tables (parsed): each
topic's publisher column names exactly the graph nodes whose policy may publish it. The
structure follows sros2's policy.xsd (version 0.2.0); no validator is installed here, so the
test checks the elements and attributes that schema allows.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from ductbot_bringup.cli import main as cli
from ductbot_bringup.graph.permissions import NODE_PUBLISHES, NODE_SUBSCRIBES, write_policies
from ductbot_control.ros import topics
from ductbot_control.ros.graph_contract import DRIVER_NODES, GRAPH_NODES, NODES

ROOT = Path(__file__).resolve().parents[2]
PLUMBING = set(NODE_PUBLISHES) | set(NODE_SUBSCRIBES)


def table_publishers() -> dict[str, str]:
    """topic -> its publisher cell, from every topic table of docs/interfaces.md."""
    rows: dict[str, str] = {}
    for line in (ROOT / "docs" / "interfaces.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 5 or not cells[0].startswith("`/"):
            continue
        for name in re.findall(r"`(/[^`]+)`", cells[0]):
            expanded = ([name.replace("<name>", r) for r in topics.RANGER_NAMES]
                        if "<name>" in name else [name])
            for topic in expanded:
                rows[topic] = rows.get(topic, "") + " " + cells[2]
    return rows


def allowed(directory: Path) -> dict[str, dict[str, set[str]]]:
    """node -> {"publish": topics, "subscribe": topics} from the generated files."""
    out: dict[str, dict[str, set[str]]] = {}
    for path in sorted(directory.glob("*.policy.xml")):
        root = ET.parse(path).getroot()
        assert root.tag == "policy" and root.attrib == {"version": "0.2.0"}
        (enclaves,) = list(root)
        assert enclaves.tag == "enclaves"
        (enclave,) = list(enclaves)
        assert enclave.tag == "enclave"
        assert enclave.attrib["path"] == f"/ductbot/{path.name.removesuffix('.policy.xml')}"
        for profiles in enclave:
            assert profiles.tag == "profiles"
            for profile in profiles:
                assert profile.tag == "profile" and profile.attrib["ns"] == "/"
                rules = out.setdefault(profile.attrib["node"],
                                       {"publish": set(), "subscribe": set()})
                for rule in profile:
                    assert rule.tag in ("topics", "services")
                    assert set(rule.attrib.values()) == {"ALLOW"} and list(rule)
                    if rule.tag == "topics":
                        for mode in rule.attrib:
                            rules[mode] |= {e.text or "" for e in rule}
    return out


@pytest.fixture(scope="module")
def generated(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, set[str]]]:
    directory = tmp_path_factory.mktemp("policies")
    paths = write_policies(directory)
    assert len(paths) == len({n.enclave for n in NODES})  # one file per node process
    return allowed(directory)


def test_each_table_row_names_exactly_the_graph_nodes_allowed_to_publish_it(
        generated: dict[str, dict[str, set[str]]]) -> None:
    rows = table_publishers()
    graph = [n.name for n in GRAPH_NODES]
    for topic, cell in rows.items():
        named = {n for n in graph if re.search(rf"\b{n}\b", cell)}
        may = {n for n in graph if topic in generated[n]["publish"]}
        assert named == may, (topic, cell)
    published = {t for n in graph for t in generated[n]["publish"]} - PLUMBING
    assert published == set(rows), "every policy topic is in the table and vice versa"


def test_a_driver_publishes_only_what_the_tables_give_a_driver(
        generated: dict[str, dict[str, set[str]]]) -> None:
    rows = table_publishers()
    for driver in DRIVER_NODES:
        for topic in generated[driver.name]["publish"] - PLUMBING:
            assert "driver" in rows[topic], topic
        assert {"/odom", "/joint_states"} <= generated[driver.name]["publish"]


def test_only_the_controller_may_command_and_only_the_plant_or_driver_send_odometry(
        generated: dict[str, dict[str, set[str]]]) -> None:
    assert {n for n, r in generated.items() if "/wheel_torques" in r["publish"]} == {
        "tracking_controller"}
    assert {n for n, r in generated.items() if "/odom" in r["publish"]} == {
        "platform_sim", "template_driver"}


def test_every_subscribed_topic_has_a_publisher_and_the_recorder_reads_all(
        generated: dict[str, dict[str, set[str]]]) -> None:
    published = {t for r in generated.values() for t in r["publish"]}
    for node, rules in generated.items():
        assert rules["subscribe"] <= published, node
    assert generated["recorder"]["subscribe"] - PLUMBING == set(topics.BY_NAME)
    assert generated["recorder"]["publish"] - PLUMBING == set()


def test_the_verb_writes_the_files_and_refuses_a_non_empty_directory(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "policies"
    assert cli.main(["security", "permissions", "--out", str(out)]) == 0
    assert (out / "tracking_controller.policy.xml").read_text().startswith(
        '<?xml version="1.0" encoding="UTF-8"?>\n<policy version="0.2.0">')
    assert "cannot" in capsys.readouterr().err
    assert cli.main(["security", "permissions", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ductbot: error: output directory")
