"""``ductbot analyze`` on a short real recording (``ductbot run``: the whole node graph,
recorded): every figure and the metrics table."""

from __future__ import annotations

import sys
from pathlib import Path

from ductbot_bringup.graph.processes import ProcessGroup, wait_until


def test_report_of_a_short_real_recording_has_every_figure_and_the_table(
        ros_env: dict[str, str], processes: ProcessGroup, tmp_path: Path) -> None:
    from ductbot_bringup.bags.reader import load_run
    from ductbot_bringup.reports.report import FIGURE_NAMES, write_report

    run_dir = tmp_path / "run"
    run = processes.start(
        "bringup", [sys.executable, "-m", "ductbot_bringup.graph.bringup", "default", "--duration",
                    "2", "--out", str(run_dir), "--quiet"], ros_env,
        log_path=tmp_path / "bringup.log")  # bringup leases its own ROS_DOMAIN_ID
    assert wait_until(lambda: run.poll() is not None, timeout_s=90.0)
    # the bag is what matters here (bringup's own exit status is tested with the graph)
    assert (run_dir / "bag" / "metadata.yaml").is_file(), (tmp_path / "bringup.log").read_text()
    recorded = load_run(run_dir)
    assert recorded.wall_lines_xy and recorded.reference_path_xy is not None
    report = write_report([recorded], tmp_path / "out", "md", transient_s=0.5)
    assert {p.stem for p in (tmp_path / "out" / "figures").glob("*.png")} == set(FIGURE_NAMES)
    text = report.read_text()
    assert "| metric | run |" in text and "| `rms_e_y_m` |" in text and "not drawn" not in text
