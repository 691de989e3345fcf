"""Sweeps and tuning on real Dask clusters: an embedded LocalCluster of 2 worker processes, and a
``dask scheduler`` + ``dask worker`` processes this module starts on 127.0.0.1 (by PID, stopped
afterwards). Resume after SIGKILL of the client, a worker killed mid-sweep, identical tables
between engines and batch sizes."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from ductbot_bringup.cli import main as cli
from ductbot_bringup.studies import tune

DASK = str(Path(sys.executable).with_name("dask"))
# without a dashboard the scheduler and workers still serve HTTP (health, metrics), on every
# interface (the scheduler on :8787, shared by parallel runs) unless told otherwise
LOOPBACK_HTTP = "127.0.0.1:0"
SWEEP = ["sweep", "default", "--set", "duration_s=0.5", "--transient-s", "0.1",
         "--grid", "brush.F_p_n=20,40", "--random", "brush.arm_period_s=uniform:1:2",
         "--runs", "3"]
SLOW = ["sweep", "default", "--set", "duration_s=2", "--transient-s", "0.5",
        "--random", "brush.F_p_n=uniform:20:40", "--runs", "12", "--batch-size", "1"]


def _table(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open() as f:
        return [{k: v for k, v in row.items() if k != "run_wall_s"} for row in csv.DictReader(f)]


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _worker(scheduler_file: Path, nanny: bool = True) -> subprocess.Popen[bytes]:
    args = [DASK, "worker", "--scheduler-file", str(scheduler_file), "--nthreads", "1",
            "--host", "127.0.0.1", "--no-dashboard", "--dashboard-address", LOOPBACK_HTTP]
    return subprocess.Popen([*args, "--nanny" if nanny else "--no-nanny"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _wait_workers(address: str, n: int) -> None:
    from distributed import Client

    with Client(address, timeout="30s") as client:
        client.wait_for_workers(n, timeout=60)


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Path]]:
    """A scheduler and 2 nanny workers as separate processes; yields (address, scheduler file)."""
    d = tmp_path_factory.mktemp("dask")
    sfile = d / "scheduler.json"
    procs = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--dashboard-address", LOOPBACK_HTTP,
                               "--scheduler-file", str(sfile)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not sfile.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(sfile.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs += [_worker(sfile), _worker(sfile)]
        _wait_workers(address, 2)
        yield address, sfile
    finally:
        for p in reversed(procs):
            _stop(p)


@pytest.fixture(scope="module")
def local_table(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict[str, str]]]:
    """The small sweep on an embedded LocalCluster with 2 worker processes, batch size 2."""
    out = tmp_path_factory.mktemp("local") / "sweep"
    assert cli.main([*SWEEP, "--workers", "2", "--batch-size", "2", "--out", str(out)]) == 0
    return out, _table(out)


def test_local_cluster_sweep_writes_table_summary_and_plots(
    local_table: tuple[Path, list[dict[str, str]]]
) -> None:
    out, rows = local_table
    assert len(rows) == 6 and len({r["run_id"] for r in rows}) == 6
    assert {r["brush.F_p_n"] for r in rows} == {"20", "40"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 6 and summary["planned"] == 6 and summary["complete"] is True
    # 6 runs, batch size 2, 2 workers: 4 chunks (a multiple of the workers) of 1-2 runs
    assert summary["workers"] == 2 and summary["chunks"] == 4 and summary["wall_s"] > 0
    assert summary["failed"] == sum(r["status"] != "ok" for r in rows)
    rms = sorted(float(r["rms_e_y_m"]) for r in rows)
    stats = summary["metrics"]["rms_e_y_m"]
    assert stats["worst"] == rms[-1] and rms[0] <= stats["p10"] <= stats["median"] <= rms[-1]
    schema = json.loads((out / "results.schema.json").read_text())
    types = {c["name"]: c["type"] for c in schema["columns"]}
    assert types["rms_e_y_m"] == "float" and types["wall_contact_any"] == "bool"
    assert [k for k in types if k != "run_wall_s"] == list(rows[0])  # the CSV header's order
    for name in ("failure_map.png", "metrics_vs_brush.F_p_n.png",
                 "metrics_vs_brush.arm_period_s.png"):
        assert (out / "plots" / name).stat().st_size > 1000


def test_scheduler_engine_and_other_batch_sizes_give_the_same_table(
    scheduler: tuple[str, Path], local_table: tuple[Path, list[dict[str, str]]],
    tmp_path: Path
) -> None:
    address, _ = scheduler
    _, reference = local_table
    same = tmp_path / "same"
    assert cli.main([*SWEEP, "--scheduler", address, "--batch-size", "2",
                     "--out", str(same)]) == 0
    assert _table(same) == reference  # same chunks: bit-identical
    other = tmp_path / "other"
    assert cli.main([*SWEEP, "--scheduler", address, "--batch-size", "5",
                     "--out", str(other)]) == 0
    rows = _table(other)
    assert [r["run_id"] for r in rows] == [r["run_id"] for r in reference]
    for a, b in zip(rows, reference, strict=True):
        assert a["status"] == b["status"]
        # batch vs single runs agree up to float rounding (offline/runner.py)
        assert float(a["rms_e_y_m"]) == pytest.approx(float(b["rms_e_y_m"]), rel=1e-9)
        assert float(a["ise_xy_m2s"]) == pytest.approx(float(b["ise_xy_m2s"]), rel=1e-9)


def _kill_when_rows(proc: subprocess.Popen[bytes], results: Path, n: int) -> int:
    """SIGKILL ``proc`` once ``results`` holds ``n`` data rows; return the rows then."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if results.exists() and len(results.read_text().splitlines()) - 1 >= n:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            return len(results.read_text().splitlines()) - 1
        time.sleep(0.02)
    pytest.fail("the sweep finished or stalled before it could be killed")


def test_client_killed_then_resumed_gives_the_uninterrupted_table(
    scheduler: tuple[str, Path], tmp_path: Path
) -> None:
    address, _ = scheduler
    full = tmp_path / "full"
    assert cli.main([*SLOW, "--scheduler", address, "--out", str(full)]) == 0
    out = tmp_path / "killed"
    argv = [sys.executable, "-m", "ductbot_bringup.cli.main", *SLOW, "--scheduler", address,
            "--out", str(out)]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=os.environ.copy())
    kept = _kill_when_rows(proc, out / "results.csv", 4)
    assert 4 <= kept < 12
    assert not (out / "summary.json").exists()  # nothing claims completeness
    assert cli.main([*SLOW, "--scheduler", address, "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["resumed"] == kept and summary["runs"] == 12 and summary["complete"]
    assert _table(out) == _table(full)


def test_worker_killed_mid_sweep_loses_and_duplicates_nothing(
    scheduler: tuple[str, Path], tmp_path: Path
) -> None:
    address, sfile = scheduler
    victim = _worker(sfile, nanny=False)
    try:
        _wait_workers(address, 3)
        out = tmp_path / "sweep"
        argv = [sys.executable, "-m", "ductbot_bringup.cli.main", *SLOW,
                "--scheduler", address, "--out", str(out)]
        client = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            _kill_when_rows(victim, out / "results.csv", 2)
            assert client.wait(timeout=180) == 0
        finally:
            _stop(client)
    finally:
        _stop(victim)
    rows = _table(out)
    assert len(rows) == 12 and len({r["run_id"] for r in rows}) == 12
    assert json.loads((out / "summary.json").read_text())["complete"] is True


def test_small_tuning_study_on_local_cluster_resumes_from_its_storage(tmp_path: Path) -> None:
    argv = ["tune", "default", "--controller", "backstepping", "--set", "duration_s=1",
            "--transient-s", "0.2", "--train-runs", "2", "--validation-runs", "2",
            "--workers", "2", "--sampler", "tpe", "--out", str(tmp_path)]
    assert cli.main([*argv, "--budget", "3"]) == 0
    import optuna

    storage = f"sqlite:///{tmp_path / 'study.db'}"
    study = optuna.load_study(study_name="tune-backstepping", storage=storage)
    assert len(study.trials) == 3
    start = tune.merged_start_gains("default", ["duration_s=1"], "backstepping")
    assert study.trials[0].params["k2"] == start["k2"]  # the starting gains come first
    assert cli.main([*argv, "--budget", "5"]) == 0
    study = optuna.load_study(study_name="tune-backstepping", storage=storage)
    assert len(study.trials) == 5 and [t.number for t in study.trials] == list(range(5))
    best = (tmp_path / "best_gains.yaml").read_text()
    assert "type: backstepping" in best and "k4:" in best
    report = json.loads((tmp_path / "validation.json").read_text())
    assert set(report["held_out"]) == {"start", "best"}
    assert report["held_out"]["best"]["runs"] == 2
    assert report["best_gains"] == {k: study.best_params[k] for k in ("k1", "k2", "k3", "k4")}
