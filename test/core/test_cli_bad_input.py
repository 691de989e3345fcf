"""Bad command-line and config input to every verb of the real ``./ductbot`` (a subprocess
each): exit 2, one line ``ductbot: error: ...`` naming the problem, no traceback, nothing left
in ``--out``. None of these starts a ROS graph or a simulation: each is refused while the
input is checked. (The one-off "compiling the ductbot ... kernels" notices of a changed core
are not error lines; bad input that needs a live graph: test/ros/faults/test_supervision.py.)
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from bag_samples import damage_middle, synthetic_series, write_bag

ROOT = Path(__file__).resolve().parents[2]
DUCTBOT = ROOT / "ductbot"
BAD_INPUT = 2

# (argv with {d} for the fixture directory and {out} for a fresh --out, needle in the message)
CASES: dict[str, tuple[list[str], str]] = {
    # no verb, unknown verb, unknown option
    "no verb": ([], "required: VERB"),
    "unknown verb": (["frobnicate"], "invalid choice: 'frobnicate'"),
    "unknown option": (["simulate", "default", "--bogus"], "unrecognized arguments: --bogus"),
    # simulate: scenario files and keys
    "scenario syntax": (["simulate", "{d}/syntax.yaml", "--out", "{out}"],
                        "syntax.yaml': not YAML"),
    "scenario not a mapping": (["simulate", "{d}/list.yaml", "--out", "{out}"], "list.yaml"),
    "scenario unknown key": (["simulate", "{d}/unknown.yaml", "--out", "{out}"], "'foo'"),
    "scenario wrong type": (["simulate", "{d}/wrong_type.yaml", "--out", "{out}"],
                            "duration_s"),
    "scenario unknown name": (["simulate", "no_such", "--out", "{out}"], "no_such"),
    "set NaN": (["simulate", "default", "--set", "duration_s=nan", "--out", "{out}"],
                "duration_s"),
    "set wrong type": (["simulate", "default", "--set", "seed=abc", "--out", "{out}"], "seed"),
    "set unknown nested key": (["simulate", "default", "--set", "controller.name=x",
                                "--out", "{out}"], "controller.name"),
    "set without =": (["simulate", "default", "--set", "seed", "--out", "{out}"], "seed"),
    "grid without values": (["simulate", "default", "--grid", "seed=", "--out", "{out}"],
                            "seed="),
    "negative transient": (["simulate", "default", "--transient-s", "-1", "--out", "{out}"],
                           "transient_s"),
    "NaN settle band": (["simulate", "default", "--settle-band-m", "nan", "--out", "{out}"],
                        "settle_band_m"),
    "not a number": (["simulate", "default", "--transient-s", "abc", "--out", "{out}"],
                     "invalid float value: 'abc'"),
    # run: refused before any node starts
    "run syntax": (["run", "{d}/syntax.yaml", "--out", "{out}"], "syntax.yaml': not YAML"),
    "run infinite duration": (["run", "default", "--duration", "inf", "--out", "{out}"],
                              "duration_s"),
    "run NaN brush force": (["run", "default", "--brush-force", "nan", "--out", "{out}"],
                            "F_p_n"),
    "run unknown controller": (["run", "default", "--controller", "pid", "--out", "{out}"],
                               "invalid choice: 'pid'"),
    "run unknown time mode": (["run", "default", "--time-mode", "fast", "--out", "{out}"],
                              "invalid choice: 'fast'"),
    "run domain not a number": (["run", "default", "--domain-id", "x", "--out", "{out}"],
                                "--domain-id"),
    "run robot syntax": (["run", "default", "--robot", "{d}/syntax.yaml", "--out", "{out}"],
                         "syntax.yaml"),
    "run robot missing": (["run", "default", "--robot", "{d}/nope.yaml", "--out", "{out}"],
                          "nope.yaml"),
    "run robot unknown key": (["run", "default", "--robot", "{d}/unknown.yaml",
                               "--out", "{out}"], "foo"),
    "run key missing": (["run", "default", "--command-key", "{d}/nope", "--out", "{out}"],
                        "command key file"),
    "run key not a key": (["run", "default", "--command-key", "{d}/syntax.yaml",
                           "--out", "{out}"], "syntax.yaml"),
    "run negative driver timeout": (["run", "default", "--driver-timeout", "-1",
                                     "--out", "{out}"], "--driver-timeout"),
    "run out not empty": (["run", "default", "--out", "{d}/full"], "not empty"),
    # analyze: not bags, damaged bags, bad flags and thresholds
    "analyze missing": (["analyze", "{d}/nope", "--out", "{out}"], "no such file"),
    "analyze text file": (["analyze", "{d}/syntax.yaml", "--out", "{out}"], "not a bag"),
    "analyze empty dir": (["analyze", "{d}/empty", "--out", "{out}"], "not a bag"),
    "analyze cut bag": (["analyze", "{d}/cut/cut.mcap", "--out", "{out}"], "ductbot recover"),
    "analyze NaN transient": (["analyze", "{d}/bag", "--transient-s", "nan", "--out", "{out}"],
                              "transient_s"),
    "analyze thresholds syntax": (["analyze", "{d}/bag", "--thresholds", "{d}/syntax.yaml",
                                   "--out", "{out}"], "syntax.yaml"),
    "analyze thresholds unknown": (["analyze", "{d}/bag", "--thresholds", "{d}/unknown.yaml",
                                    "--out", "{out}"], "foo"),
    "analyze unknown format": (["analyze", "{d}/bag", "--format", "pdf", "--out", "{out}"],
                               "invalid choice: 'pdf'"),
    # replay
    "replay missing": (["replay", "{d}/nope"], "no such file"),
    "replay text file": (["replay", "{d}/syntax.yaml"], "not a bag"),
    "replay damaged bag": (["replay", "{d}/damaged", "--rate", "1000"], "damaged bag"),
    "replay zero rate": (["replay", "{d}/bag", "--rate", "0"], "rate"),
    "replay NaN rate": (["replay", "{d}/bag", "--rate", "nan"], "rate"),
    "replay no subscribers": (["replay", "{d}/bag", "--min-subscribers", "-1"],
                              "min_subscribers"),
    "replay unknown topic": (["replay", "{d}/bag", "--topics", "/nope"], "/nope"),
    # recover
    "recover missing": (["recover", "{d}/nope", "--out", "{out}"], "no such file"),
    "recover text file": (["recover", "{d}/syntax.yaml", "--out", "{out}"], "not an MCAP"),
    "recover empty dir": (["recover", "{d}/empty", "--out", "{out}"], "no .mcap or .db3"),
    # sweep and tune: the design and the engine flags
    "sweep zero runs": (["sweep", "default", "--runs", "0", "--out", "{out}"], "--runs"),
    "sweep unknown distribution": (["sweep", "default", "--random", "seed=bogus:1:2",
                                    "--out", "{out}"], "bogus"),
    "sweep unknown grid key": (["sweep", "default", "--grid", "nope=1,2", "--out", "{out}"],
                               "nope"),
    "sweep zero batch": (["sweep", "default", "--batch-size", "0", "--out", "{out}"],
                         "--batch-size"),
    "sweep scheduler not an address": (["sweep", "default", "--scheduler", "notaurl",
                                        "--out", "{out}"], "not a Dask address"),
    "tune scheduler unknown protocol": (["tune", "default", "--controller", "pd_backstepping",
                                         "--budget", "2", "--scheduler", "foo://h:1",
                                         "--out", "{out}"], "not a Dask address"),
    "sweep negative workers": (["sweep", "default", "--workers", "-1", "--out", "{out}"],
                               "--workers"),
    "tune zero budget": (["tune", "default", "--controller", "pd_backstepping", "--budget", "0",
                          "--out", "{out}"], "--budget"),
    "tune no controller": (["tune", "default", "--budget", "2", "--out", "{out}"],
                           "--controller"),
    "tune tuning syntax": (["tune", "default", "--controller", "pd_backstepping", "--budget",
                            "2", "--tuning", "{d}/syntax.yaml", "--out", "{out}"],
                           "syntax.yaml: not YAML"),
    "tune negative train runs": (["tune", "default", "--controller", "pd_backstepping",
                                  "--budget", "2", "--train-runs", "-1", "--out", "{out}"],
                                 "-1"),
    "tune unknown storage": (["tune", "default", "--controller", "pd_backstepping", "--budget",
                              "2", "--storage", "bogus://x", "--out", "{out}"], "--storage"),
    # check-driver: refused before it looks for a driver
    "check-driver domain": (["check-driver", "--domain-id", "500"], "0..101"),
    "check-driver NaN limit": (["check-driver", "--tau-max", "nan"], "tau_max_nm"),
    "check-driver negative timeout": (["check-driver", "--command-timeout", "-1"],
                                      "command_timeout_s"),
    "check-driver fraction": (["check-driver", "--fraction", "2"], "fraction"),
    "check-driver key missing": (["check-driver", "--command-key", "{d}/nope"],
                                 "command key file"),
    # bench, study, security
    "bench NaN duration": (["bench", "offline", "--duration-s", "nan"], "duration_s"),
    "bench graph negative duration": (["bench", "graph", "--duration-s", "-1"],
                                      "--duration-s"),
    "bench unknown kind": (["bench", "fastest"], "invalid choice: 'fastest'"),
    "study NaN duration": (["study", "reproduction", "--duration", "nan", "--out", "{out}"],
                           "--duration"),
    "study unknown": (["study", "everything"], "invalid choice: 'everything'"),
    "security out not empty": (["security", "permissions", "--out", "{d}/full"],
                               "not an empty directory"),
    "security unknown action": (["security", "grant"], "invalid choice: 'grant'"),
}


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Bad config files, a non-empty directory, an empty one, a good bag, a cut and a
    damaged copy of it."""
    d = tmp_path_factory.mktemp("inputs")
    (d / "syntax.yaml").write_text("duration_s: [1,\n")
    (d / "list.yaml").write_text("- 1\n- 2\n")
    (d / "unknown.yaml").write_text("foo: 1\n")
    (d / "wrong_type.yaml").write_text("duration_s: soon\n")
    (d / "empty").mkdir()
    (d / "full").mkdir()
    (d / "full" / "keep.txt").write_text("not ours\n")
    write_bag(d / "bag", synthetic_series(300, 0.1))
    data = next((d / "bag").glob("*.mcap")).read_bytes()
    (d / "cut").mkdir()
    (d / "cut" / "cut.mcap").write_bytes(data[: len(data) // 2])
    write_bag(d / "damaged", synthetic_series(2000, 0.01))
    damage_middle(next((d / "damaged").glob("*.mcap")), seed=7)
    return d


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_is_one_line_exit_2_and_leaves_nothing(case: str, inputs: Path,
                                                          tmp_path: Path) -> None:
    argv, needle = CASES[case]
    out = tmp_path / "out"
    args = [a.format(d=inputs, out=out) for a in argv]
    before = sorted(p.relative_to(inputs) for p in inputs.rglob("*"))
    result = subprocess.run([str(DUCTBOT), *args], capture_output=True, text=True,
                            cwd=tmp_path, timeout=120)
    lines = [line for line in result.stderr.splitlines()
             if not line.startswith("compiling the ductbot ")]
    assert result.returncode == BAD_INPUT, (result.returncode, result.stderr)
    assert len(lines) == 1 and lines[0].startswith("ductbot: error: "), result.stderr
    assert needle in lines[0], lines[0]
    assert "Traceback" not in result.stderr and result.stdout == ""
    assert not out.exists() and sorted(tmp_path.iterdir()) == []  # nothing created, not runs/
    assert sorted(p.relative_to(inputs) for p in inputs.rglob("*")) == before
