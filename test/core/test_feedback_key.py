"""The scenario key ``feedback`` and the verbs that honour it."""

from __future__ import annotations

import json

import pytest

from ductbot_bringup.cli.main import main
from ductbot_bringup.graph.node_params import node_parameters
from ductbot_bringup.offline.scenario import load_scenario


def test_feedback_key_is_validated():
    # product scenarios run on the localizer, the paper reproductions on the true pose
    assert load_scenario("default").feedback == "localizer"
    assert load_scenario("duct_bend").feedback == "localizer"
    assert load_scenario("paper_pd_backstepping_40n").feedback == "truth"
    assert load_scenario("paper_backstepping_40n").feedback == "truth"
    assert load_scenario("default", ["feedback=truth"]).feedback == "truth"
    with pytest.raises(ValueError, match="feedback"):
        load_scenario("default", ["feedback=gps"])
    with pytest.raises(ValueError, match="needs a duct"):
        load_scenario("default", ["feedback=localizer", "duct.enabled=false"])


def test_simulate_runs_each_feedback_and_says_which(capsys, tmp_path):
    grid = "feedback=truth,wheel_odometry,localizer"
    assert main(["simulate", "default", "--set", "duration_s=0.5", "--grid", grid,
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for feedback in ("truth", "wheel_odometry", "localizer"):
        name = f"default-feedback={feedback}"
        row = next(line for line in out.splitlines() if line.startswith(name + " "))
        assert row.split()[1] == feedback  # the summary's feedback column
        metrics = json.loads((tmp_path / name / "metrics.json").read_text())
        assert metrics["feedback"] == feedback


@pytest.mark.parametrize("feedback, outputs, topic, localizer", [
    ("truth", "truth", "/odom", False), ("wheel_odometry", "driver", "/odom", False),
    ("localizer", "driver", "/localizer/odom", True)])
def test_graph_parameters_follow_the_feedback(feedback, outputs, topic, localizer):
    params = node_parameters(load_scenario("duct_bend", [f"feedback={feedback}"]), "lockstep",
                             recording=True)
    assert params["platform_sim"]["outputs"] == outputs
    assert params["tracking_controller"]["feedback_topic"] == topic
    assert ("duct_localizer" in params) == localizer
    if localizer:
        loc = params["duct_localizer"]
        assert loc["required_subscribers.estimate"] == 2  # controller + recorder
        assert len(loc["rangers.mounts_xyyaw"]) == 12
        assert len(loc["duct_map.centreline_xy"]) > 4  # the bend's sampled centre line


def test_the_localizer_is_calibrated_for_the_rigid_plant_it_runs_on() -> None:
    """The encoder scale the localizer starts from matches the plant's encoders: the rigid
    plant's measure the distance travelled (scale 1; the slip plant's over-read it, 0.977).
    With the slip plant's scale on the rigid plant the estimate drifts 2.3 % of the distance
    (35 mm in 30 s at 0.05 m/s); calibrated, the pose estimate error stays within 10 mm."""
    import numpy as np

    from ductbot_bringup.offline.runner import run_scenario
    from ductbot_bringup.offline.sensing import sensor_config

    scenario = load_scenario("default", ["plant.fidelity=rigid", "duration_s=30"])
    assert sensor_config(scenario).localizer.encoder_scale_0 == 1.0
    s = run_scenario(scenario).series
    error_m = np.hypot(s["x_est_m"] - s["x_m"], s["y_est_m"] - s["y_m"])
    assert np.nanmax(error_m) < 0.010
