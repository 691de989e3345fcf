"""End to end with a real Docker engine and the real image (docker/Dockerfile.pypi).

Run by scripts/test-docker.sh (and so by .ci/run), which starts the engine, builds the image and
sets DUCTBOT_DOCKER_E2E=1; skipped otherwise, so the ordinary test run stays fast and never
touches an engine. Every container runs with --network none or --network host: the test checks
that no bridge network exists before and after. Every ROS process on either side runs with
LOCALHOST discovery and a ROS_DOMAIN_ID leased for the test.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from ductbot_bringup.bags.reader import read_bag
from ductbot_bringup.bags.recorder import report_path
from ductbot_bringup.graph.processes import DomainLease, ros_environment

ROOT = Path(__file__).resolve().parents[2]
IMAGE = os.environ.get("DUCTBOT_IMAGE", "ductbot:pypi")
RECORDER = ROOT / "install/ductbot_bringup/lib/ductbot_bringup/recorder"

pytestmark = pytest.mark.skipif(
    os.environ.get("DUCTBOT_DOCKER_E2E") != "1",
    reason="Docker end-to-end tests run through scripts/test-docker.sh (DUCTBOT_DOCKER_E2E=1)")


def docker(*args: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["docker", *args], capture_output=True, text=True, timeout=timeout_s)


def networks() -> set[str]:
    listed = docker("network", "ls", "--format", "{{.Driver}} {{.Name}}")
    assert listed.returncode == 0, listed.stderr
    return set(listed.stdout.splitlines())


@pytest.fixture
def domain_id() -> Iterator[int]:
    lease = DomainLease()
    yield lease.domain_id
    lease.release()


@pytest.fixture(autouse=True)
def no_bridge_network() -> Iterator[None]:
    """The engine has only the host and none networks, before and after each test."""
    assert docker("image", "inspect", IMAGE).returncode == 0, f"no image {IMAGE}"
    assert networks() == {"host host", "null none"}
    yield
    assert networks() == {"host host", "null none"}


def analyze(bag: Path, out: Path) -> subprocess.CompletedProcess[str]:
    """The host's ``ductbot analyze`` (the workspace's venv, not the image's)."""
    return subprocess.run([str(ROOT / "ductbot"), "analyze", str(bag), "--out", str(out)],
                          capture_output=True, text=True, timeout=120)


def loss_report(bag: Path) -> dict[str, object]:
    report = json.loads(report_path(bag).read_text())
    assert isinstance(report, dict)
    return report


def recorded_span_s(bag: Path) -> float:
    t_s = read_bag(bag).series["t_s"]
    return float(t_s[-1] - t_s[0])


def sim_time_seen_s(domain_id: int, span_s: float, timeout_s: float) -> float:
    """Watch ``/clock`` on the host until it has advanced ``span_s`` (or ``timeout_s`` of wall
    time passed); the sim time it advanced. The simulator steps on a wall-clock timer, which
    falls behind on a loaded machine: waiting for sim time, not wall time, keeps the test honest.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from rosgraph_msgs.msg import Clock

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node("e2e_clock_probe", context=context)
    stamps_s: list[float] = []

    def on_clock(message: Any) -> None:
        stamps_s.append(message.clock.sec + 1e-9 * message.clock.nanosec)

    node.create_subscription(Clock, "/clock", on_clock, qos_profile_sensor_data)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline and (not stamps_s or stamps_s[-1] - stamps_s[0] < span_s):
            executor.spin_once(timeout_sec=0.2)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return stamps_s[-1] - stamps_s[0] if stamps_s else 0.0


def test_a_scenario_run_offline_in_the_image_writes_a_bag_the_host_analyzes(
        tmp_path: Path, domain_id: int) -> None:
    data = tmp_path / "data"
    data.mkdir()
    run = docker("run", "--rm", "--network", "none", "-v", f"{data}:/data",
                 "-e", f"ROS_DOMAIN_ID={domain_id}", IMAGE,
                 "default", "--duration", "10", "--domain-id", str(domain_id),
                 "--out", "/data/run", "--quiet", timeout_s=300)
    assert run.returncode == 0, run.stdout + run.stderr
    bag = data / "run" / "bag"
    report = loss_report(bag)
    assert report["lost_total"] == 0
    assert isinstance(report["messages"], dict) and report["messages"]["/odom"] > 0
    assert recorded_span_s(bag) >= 9.9
    analysis = analyze(bag, tmp_path / "analysis")
    assert analysis.returncode == 0, analysis.stderr
    assert (tmp_path / "analysis" / "report.md").is_file()


def test_the_kernels_compiled_at_build_time_load_from_the_cache_as_any_user() -> None:
    run = docker("run", "--rm", "--network", "none", "--user", "4321:4321", IMAGE,
                 "ductbot", "simulate", "default", "--set", "duration_s=1", "--out", "/tmp/s",
                 timeout_s=300)
    assert run.returncode == 0, run.stderr
    assert "compiling" not in run.stderr, run.stderr  # the announce line of a cold cache


def test_numba_caches_a_new_function_as_any_user() -> None:
    code = ("import numba\n"
            "f = numba.njit(cache=True)(lambda x: 2 * x)\n"
            "assert f(21) == 42\n")
    count = "find \"$NUMBA_CACHE_DIR\" -type f | wc -l"
    script = f"cat > /tmp/m.py <<'PY'\n{code}PY\n{count}; python /tmp/m.py; {count}"
    run = docker("run", "--rm", "--network", "none", "--user", "4321:4321", IMAGE,
                 "bash", "-c", script)
    assert run.returncode == 0, run.stderr
    before, after = map(int, run.stdout.split()[-2:])
    assert after > before, "numba wrote no cache files"


def test_an_unknown_node_is_one_line_and_exit_code_2() -> None:
    run = docker("run", "--rm", "--network", "none", IMAGE, "node", "ductbot_sim", "nope")
    assert run.returncode == 2
    assert run.stderr.strip().count("\n") == 0 and "no node 'nope'" in run.stderr


def test_the_node_containers_on_the_host_network_are_recorded_on_the_host(
        tmp_path: Path, domain_id: int, monkeypatch: pytest.MonkeyPatch) -> None:
    project = f"ductbot-e2e-{domain_id}"
    compose = [sys.executable, str(ROOT / "docker/compose_host.py")]
    env = ros_environment(domain_id, log_dir=tmp_path / "ros_log")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # this process's probe
    bag = tmp_path / "bag"
    try:
        up = subprocess.run([*compose, "up", "--domain-id", str(domain_id), "--project", project,
                             "--image", IMAGE], capture_output=True, text=True, timeout=120)
        assert up.returncode == 0, up.stderr
        assert len(up.stdout.split()) == 3  # sim, controller, reference
        recorder = subprocess.Popen([str(RECORDER), "--out", str(bag)], env=env,
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        try:
            # at least 10 s of the graph after the recorder's discovery (margin: 2 s sim time)
            assert sim_time_seen_s(domain_id, 12.0, timeout_s=120.0) >= 12.0
        finally:
            recorder.send_signal(signal.SIGINT)
            output, _ = recorder.communicate(timeout=30)
        assert recorder.returncode == 0, output.decode(errors="replace")
    finally:
        subprocess.run([*compose, "down", "--project", project], timeout=120)
    report = loss_report(bag)
    messages = report["messages"]
    assert isinstance(messages, dict)
    # one topic of each container: simulator, controller, reference publisher
    for topic in ("/odom", "/wheel_torques", "/reference/state"):
        assert messages[topic] > 0, f"nothing recorded on {topic}: {messages}"
    assert report["lost_total"] == 0
    assert recorded_span_s(bag) >= 10.0
    # the test stops the 60 s scenario after >= 10 s: analyze reports it, says "cut short", exits 1
    analysis = analyze(bag, tmp_path / "analysis")
    assert analysis.returncode == 1 and "run cut short at t = " in analysis.stderr
    assert (tmp_path / "analysis" / "report.md").is_file()
    assert docker("ps", "-aq", "--filter", f"label=org.ductbot.project={project}").stdout == ""
