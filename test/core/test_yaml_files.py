"""Reading a YAML mapping from a file: each bad file is one ValueError line naming the file."""

from __future__ import annotations

from pathlib import Path

import pytest

from ductbot_bringup.cli import main as cli
from ductbot_bringup.offline.scenario import load_scenario
from ductbot_bringup.yaml_files import read_yaml_mapping


def _one_line_error(path: Path) -> str:
    with pytest.raises(ValueError) as err:
        read_yaml_mapping(path, f"robot file {path}")
    text = str(err.value)
    assert "\n" not in text and text.startswith(f"robot file {path}: "), text
    return text[len(f"robot file {path}: "):]


def test_a_mapping_is_returned_and_an_empty_file_is_an_empty_mapping(tmp_path: Path) -> None:
    path = tmp_path / "robot.yaml"
    path.write_text("platform: {m_kg: 16.0}\n")
    assert read_yaml_mapping(path, "robot file") == {"platform": {"m_kg": 16.0}}
    path.write_text("")
    assert read_yaml_mapping(path, "robot file") == {}


def test_unreadable_paths_say_cannot_read(tmp_path: Path) -> None:
    assert _one_line_error(tmp_path / "absent.yaml") == "cannot read (No such file or directory)"
    assert _one_line_error(tmp_path) == "cannot read (Is a directory)"


def test_text_that_is_not_yaml_gives_the_parsers_first_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("platform: {m_kg: [\n")  # the parser's message spans several lines
    assert _one_line_error(path) == \
        "not YAML (line 2, column 1: expected the node content, but found '<stream end>')"
    path.write_bytes(b"\xff\xfe\x00binary")
    assert _one_line_error(path) == "not YAML (not UTF-8 text)"


def test_a_top_level_that_is_not_a_mapping_names_its_type(tmp_path: Path) -> None:
    path = tmp_path / "list.yaml"
    path.write_text("[1, 2]\n")
    assert _one_line_error(path) == "must be a mapping, got list"
    path.write_text("just text\n")
    assert _one_line_error(path) == "must be a mapping, got str"


def test_a_scenario_file_that_is_not_a_mapping_is_refused_naming_it(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("- duration_s: 1\n")
    with pytest.raises(ValueError, match=f"^scenario file '{path}': must be a mapping, got list$"):
        load_scenario(path)


@pytest.mark.parametrize("verb", [
    ["simulate", "{bad}"],
    ["tune", "straight_no_brush", "--controller", "backstepping", "--budget", "1",
     "--tuning", "{bad}"],
    ["analyze", "{run}", "--thresholds", "{bad}"],
])
def test_verbs_given_a_non_yaml_file_exit_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], verb: list[str]
) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("key: [\n")
    run = tmp_path / "run"
    if "{run}" in verb:  # analyze needs a run to get as far as its thresholds
        assert cli.main(["simulate", "straight_no_brush", "--set", "duration_s=0.2",
                         "--out", str(run)]) == 0
        capsys.readouterr()
    argv = [a.format(bad=bad, run=run / "straight_no_brush") for a in verb]
    assert cli.main([*argv, "--out", str(tmp_path / "out")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert str(bad) in lines[0] and ": not YAML (line 2, column 1" in lines[0], lines
