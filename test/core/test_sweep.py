"""Sweep designs, the chunk task, the streamed table and bad input (no Dask cluster here;
the multi-process tests are in test_sweep_cluster.py)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numba
import numpy as np
import pytest

from ductbot_bringup.cli import main as cli
from ductbot_bringup.offline.metrics import compute_metrics
from ductbot_bringup.offline.runner import run_batch
from ductbot_bringup.offline.scenario import scenario_from_dict
from ductbot_bringup.studies import design as dsg
from ductbot_bringup.studies import sweep
from ductbot_bringup.studies import sweep_output as output

SHORT = ["duration_s=0.5"]


def test_distributions_parse_and_draw_in_range() -> None:
    rng = np.random.default_rng(0)
    u = dsg.parse_distribution("k", "uniform:2:3").sample(rng, 200)
    assert all(2.0 <= v < 3.0 for v in u)
    i = dsg.parse_distribution("k", "int:1:3").sample(rng, 200)
    assert set(i) == {1, 2, 3}
    c = dsg.parse_distribution("k", "choice:slip,rigid").sample(rng, 50)
    assert set(c) == {"slip", "rigid"}
    n = dsg.parse_distribution("k", "normal:10:0.5").sample(rng, 500)
    assert abs(float(np.mean(n)) - 10.0) < 0.1


@pytest.mark.parametrize("text, message", [
    ("uniform:3:3", "empty range"), ("uniform:4:3", "empty range"), ("int:5:4", "empty range"),
    ("normal:0:0", "SIGMA must be > 0"), ("normal:0:nan", "not finite"),
    ("uniform:-inf:1", "not finite"), ("uniform:a:1", "not a number"),
    ("int:1.5:3", "not an integer"), ("choice:", "choice needs values"),
    ("gamma:1:2", "unknown distribution"), ("uniform:1", "expected uniform:A:B"),
])
def test_bad_distributions_name_the_problem(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        dsg.parse_distribution("k", text)


def test_design_is_the_product_with_common_prefix_stable_draws() -> None:
    d = dsg.build_design(["default"], SHORT, ["brush.F_p_n=20,40"],
                         ["brush.arm_period_s=uniform:1:2"], runs=3, seed=7)
    assert len(d.runs) == 6 and d.keys == ("seed", "brush.F_p_n", "brush.arm_period_s")
    periods = [[s.params["brush.arm_period_s"] for s in d.runs if s.params["brush.F_p_n"] == f]
               for f in (20, 40)]
    assert periods[0] == periods[1]  # common random numbers across grid points
    assert [s.params["seed"] for s in d.runs[:3]] == [1, 2, 3]  # base seed + draw
    longer = dsg.build_design(["default"], SHORT, ["brush.F_p_n=20,40"],
                              ["brush.arm_period_s=uniform:1:2"], runs=5, seed=7)
    assert [s.run_id for s in longer.runs if s.draw < 3] == [s.run_id for s in d.runs]
    other = dsg.build_design(["default"], SHORT, [], ["brush.arm_period_s=uniform:1:2"], 3, 8)
    assert [s.params["brush.arm_period_s"] for s in other.runs] != periods[0]
    assert len({s.run_id for s in d.runs}) == 6


def test_equal_runs_are_merged_and_ids_ignore_the_name() -> None:
    d = dsg.build_design(["default"], SHORT, ["brush.F_p_n=30,30.0"], (), runs=2)
    assert len(d.runs) == 2 and d.merged == 2
    data = dict(d.runs[0].data)
    assert dsg.run_id({**data, "name": "other"}) == d.runs[0].run_id
    assert dsg.run_id({**data, "seed": 99}) != d.runs[0].run_id


@pytest.mark.parametrize("grid, random, message", [
    (["brush.F_q_n=1,2"], [], "unknown key"),
    (["brush.F_p_n=-5,3"], [], "F_p_n must be >= 0"),
    ([], ["plant.fidelity=choice:slip,bogus"], "must be one of"),
    (["brush.F_p_n=1,2"], ["brush.F_p_n=uniform:1:2"], "both in --grid and --random"),
    (["brush.F_p_n=1,,2"], [], "empty value"),
    (["brush.F_p_n"], [], "expected key.path=v1,v2"),
])
def test_bad_designs_are_rejected_up_front(grid: list[str], random: list[str],
                                           message: str) -> None:
    with pytest.raises(ValueError, match=message):
        dsg.build_design(["default"], SHORT, grid, random)


def test_chunk_rows_hold_params_metrics_and_failure_reasons() -> None:
    d = dsg.build_design(["straight_no_brush"], SHORT, ["duct.width_m=0.8,0.2"], (), runs=1)
    ok_spec, wall_spec = d.runs
    bad = dsg.RunSpec("bad0000000000000", "bad", "straight_no_brush", 0, {"seed": 1},
                      {**ok_spec.data, "duration_s": -1.0})
    threads = numba.get_num_threads()
    rows = {r["run_id"]: r for r in sweep.run_chunk([ok_spec, wall_spec, bad], 0.1)}
    assert numba.get_num_threads() == threads  # one thread inside the task, restored after
    ok, wall, invalid = rows[ok_spec.run_id], rows[wall_spec.run_id], rows[bad.run_id]
    assert ok["status"] == "ok" and ok["duct.width_m"] == 0.8
    series = run_batch([scenario_from_dict(ok_spec.data)])[0].series
    assert ok["rms_e_y_m"] == pytest.approx(compute_metrics(series, transient_s=0.1)["rms_e_y_m"])
    steady = series["t_s"] >= 0.1
    ise = float(np.sum(series["e_x_m"][steady] ** 2 + series["e_y_m"][steady] ** 2) * 0.01)
    assert ok[sweep.ISE] == pytest.approx(ise)
    assert wall["status"] == "failed" and wall["reason"] == "wall_contact"
    assert wall["wall_contact_any"] is True
    assert invalid["status"] == "failed" and invalid["reason"].startswith("invalid:")
    assert "duration_s" in invalid["reason"]
    assert set(sweep.columns(d)) >= set(ok)


def test_schema_gives_types_and_units_and_reads_the_table_back_typed(tmp_path: Path) -> None:
    d = dsg.build_design(["straight_no_brush"], SHORT, ["duct.width_m=0.8,0.2"],
                         ["controller.gains.k4=uniform:5:15"], runs=1)
    rows = sweep.run_chunk(d.runs, 0.1)
    cols = sweep.columns(d)
    writer = output.ResultsWriter(tmp_path, cols)
    writer.append(rows)
    writer.close()
    output.write_schema(tmp_path, cols, rows, sweep.DESCRIPTIONS)
    schema = {c["name"]: c for c in json.loads((tmp_path / output.SCHEMA).read_text())["columns"]}
    assert list(schema) == cols
    expect = {"run_id": ("string", "1"), "draw": ("int", "1"), "seed": ("int", "1"),
              "duct.width_m": ("float", "m"), "controller.gains.k4": ("float", None),
              "wall_contact_any": ("bool", "1"), "rms_e_omega_r_radps": ("float", "rad/s"),
              sweep.ISE: ("float", "m^2 s"), "settling_time_s": ("float", "s"),
              "saturation_fraction": ("float", "1"), "reason": ("string", "1")}
    for name, (kind, unit) in expect.items():
        assert (schema[name]["type"], schema[name]["unit"]) == (kind, unit), name
    table = output.read_results(tmp_path)
    assert [r["run_id"] for r in table] == [r["run_id"] for r in rows]
    types = {"bool": bool, "int": int, "float": float, "string": str}
    for got, want in zip(table, rows, strict=True):
        for name, value in got.items():  # every cell of its declared type, or null
            assert value is None or type(value) is types[schema[name]["type"]], name
            if isinstance(value, float) and math.isfinite(value):
                assert value == want[name], name  # repr round trip: exact
    assert table[1]["wall_contact_any"] is True and table[1]["reason"] == "wall_contact"
    assert table[0]["reason"] is None  # an empty cell: null


def test_writer_dedups_drops_a_torn_line_and_refuses_another_sweep(tmp_path: Path) -> None:
    cols = ["run_id", "x", "status"]
    w = output.ResultsWriter(tmp_path, cols)
    assert w.append([{"run_id": "a", "x": 1.5, "status": "ok"},
                     {"run_id": "a", "x": 9.0, "status": "ok"},
                     {"run_id": "b", "x": None, "status": "failed"}]) == 2
    w.close()
    with (tmp_path / output.RESULTS).open("a") as f:
        f.write("c,2.0,o")  # a client killed mid-line
    again = output.ResultsWriter(tmp_path, cols)
    assert sorted(again.rows) == ["a", "b"] and again.rows["a"]["x"] == 1.5
    assert again.rows["b"]["x"] is None
    assert again.append([{"run_id": "b", "x": 3.0, "status": "ok"},
                         {"run_id": "c", "x": 2.0, "status": "ok"}]) == 1
    again.finalize(["c", "a", "b"])
    lines = (tmp_path / output.RESULTS).read_text().splitlines()
    assert [ln.split(",")[0] for ln in lines] == ["run_id", "c", "a", "b"]
    with pytest.raises(ValueError, match="another sweep"):
        output.ResultsWriter(tmp_path, ["run_id", "y", "status"])


def test_a_sweep_directory_of_another_code_version_is_not_resumed(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Rows computed by another version of the core or config are never read back as this
    version's: the design file records the code fingerprint, a mismatch is refused."""
    d = dsg.build_design(["straight_no_brush"], SHORT, [], (), runs=1)
    sweep._check_design_file(tmp_path, d)
    sweep._check_design_file(tmp_path, d)  # the same code resumes
    monkeypatch.setattr(sweep, "code_fingerprint", lambda: "another-version")
    with pytest.raises(ValueError, match="another version of the code"):
        sweep._check_design_file(tmp_path, d)


def test_metric_stats_median_percentiles_worst_and_flags() -> None:
    rows = [{"m": float(v), "f": v > 7} for v in range(1, 11)] + [{"m": math.inf, "f": None}]
    s = output.metric_stats(rows, "m")
    assert s["n"] == 10 and s["non_finite"] == 1
    assert s["median"] == pytest.approx(5.5) and s["p10"] == pytest.approx(1.9)
    assert s["p90"] == pytest.approx(9.1) and s["worst"] == 10.0
    assert output.metric_stats([{"m": -3.0}, {"m": 2.0}], "m")["worst"] == -3.0
    assert output.metric_stats(rows, "f") == {"n": 10, "fraction_true": pytest.approx(0.3)}


def test_chunks_keep_vectorisable_runs_together() -> None:
    d = dsg.build_design(["default"], SHORT, ["brush.F_p_n=20,40"], (), runs=3)
    parts = sweep.chunks(d.runs, 3)
    assert [len(p) for p in parts] == [3, 3]
    assert all(len({s.params["brush.F_p_n"] for s in p}) == 1 for p in parts)


def test_chunks_are_a_multiple_of_the_workers_and_differ_by_at_most_one_run() -> None:
    d = dsg.build_design(["default"], SHORT, (), (), runs=10)
    for batch, workers, sizes in ((32, 2, [5, 5]), (3, 2, [2, 3, 2, 3]), (4, 1, [3, 3, 4]),
                                  (2, 4, [1, 1, 1, 2, 1, 1, 1, 2]), (1, 3, [1] * 10)):
        parts = sweep.chunks(d.runs, batch, workers)
        assert [len(p) for p in parts] == sizes
        assert [s.run_id for p in parts for s in p] == [s.run_id for s in d.runs]
    assert sweep.chunks([], 4, 2) == []


@pytest.mark.parametrize("argv, message", [
    (["--grid", "brush.F_q_n=1,2"], "unknown key"),
    (["--random", "brush.F_p_n=uniform:3:3"], "empty range"),
    (["--random", "brush.F_p_n=normal:30:nan"], "not finite"),
    (["--batch-size", "0"], "--batch-size must be >= 1"),
    (["--runs", "0"], "--runs must be >= 1"),
    (["--workers", "0"], "--workers must be >= 1"),
    (["--connect-timeout-s", "0"], "--connect-timeout-s must be > 0"),
])
def test_cli_bad_input_exits_2_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    out = tmp_path / "out"
    code = cli.main(["sweep", "default", "--set", "duration_s=0.5", "--out", str(out), *argv])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert "Traceback" not in err and not out.exists()


def test_cli_scheduler_that_does_not_answer_exits_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    code = cli.main(["sweep", "default", "--set", "duration_s=0.5", "--out", str(out),
                     "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout-s", "1"])
    err = capsys.readouterr().err
    assert code == 1 and "does not answer" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
