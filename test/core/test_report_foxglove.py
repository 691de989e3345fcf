"""Foxglove layout: its topics are the topic contract's, its plot fields exist in the message
definitions, it has the 3D and plot panels, and it lands next to the bag."""

from __future__ import annotations

import json
from pathlib import Path

from bag_samples import synthetic_series, typestore, write_bag

from ductbot_bringup.reports.foxglove import (
    FIXED_FRAME,
    LAYOUT_FILE,
    layout,
    layout_directory,
    layout_topics,
    write_layout,
)
from ductbot_control.ros.topics import BY_NAME


def _leaves(node: object) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert isinstance(node, dict)
    return _leaves(node["first"]) + _leaves(node["second"])


def test_layout_topics_are_the_contracts_and_fields_exist() -> None:
    data = layout(0.95)
    expected = {"/odom", "/reference/path", "/duct/markers", "/controller/tracking_error",
                "/wheel_torques", "/ultrasonic/left", "/ultrasonic/right"}
    assert layout_topics(data) == expected
    assert expected <= set(BY_NAME)  # every one is a contract topic
    store = typestore()
    for config in data["configById"].values():
        for path in config.get("paths", []):
            topic, field = path["value"].split(".", 1)
            fields = [name for name, _ in store.fielddefs[BY_NAME[topic].type_name][1]]
            assert field in fields, path["value"]


def test_layout_panels_and_mosaic() -> None:
    data = layout(0.8)
    assert sorted(_leaves(data["layout"])) == sorted(data["configById"])
    three_d = next(c for k, c in data["configById"].items() if k.startswith("3D!"))
    assert three_d["followTf"] == FIXED_FRAME == "odom"
    torques = data["configById"]["Plot!torques"]
    assert (torques["minYValue"], torques["maxYValue"]) == (-0.8, 0.8)
    assert "0.8 N m" in torques["foxglovePanelTitle"]
    assert all(k.split("!")[0] in ("3D", "Plot") for k in data["configById"])


def test_layout_lands_next_to_the_bag(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    bag = write_bag(run_dir / "bag", synthetic_series(10))
    assert layout_directory(bag) == run_dir  # the bag directory
    assert layout_directory(run_dir) == run_dir  # a run directory holding it
    assert layout_directory(next(bag.glob("*.mcap"))) == run_dir  # the .mcap inside it
    offline = tmp_path / "offline"
    offline.mkdir()
    (offline / "timeseries.csv").write_text("t_s\n0\n")
    assert layout_directory(offline) is None
    written = write_layout(run_dir, 0.95)
    assert written == run_dir / LAYOUT_FILE
    assert json.loads(written.read_text()) == layout(0.95)
