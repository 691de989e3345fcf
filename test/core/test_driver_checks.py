"""check-driver's pure checks on synthetic recordings, and the template driver's motor model.

The recordings come from a synthetic run of the conformance windows against the template's
CommandChecker + Watchdog + MotorModel at 100 Hz, with the faults the checks must name switched
on one at a time; every check must pass on the conformant run and the named one fail on each fault.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import pytest

from ductbot_bringup.driver_check import checks
from ductbot_bringup.driver_check.checks import (
    DiagSample,
    OdomSample,
    Recording,
    WheelSample,
    Window,
)
from ductbot_bringup.driver_check.runner import Plan
from ductbot_sim.core.command_gate import ACCEPTED, CommandChecker, Watchdog
from ductbot_sim.core.commander import CommanderGuard
from ductbot_sim.core.motor_driver import MotorModel, MotorParams

DT_S = 0.01
PLAN = Plan()
COV = tuple(1e-4 if i % 7 == 0 else 0.0 for i in range(36))


@dataclass(frozen=True)
class Faults:
    apply_everything: bool = False   # no validation: applies NaN and over-limit torque
    no_watchdog: bool = False
    future_lead_s: float = 0.0       # odometry stamped this far ahead
    zero_covariance: bool = False
    no_commander_rule: bool = False  # applies a foreign node's commands


def synthetic_run(faults: Faults = Faults()) -> Recording:
    """The runner's window sequence played against a gate + motor model (no ROS)."""
    valid, over = PLAN.valid_nm, 1.5 * PLAN.tau_max_nm
    shift = 3.0 * PLAN.command_timeout_s
    checker = CommandChecker(PLAN.tau_max_nm, round(PLAN.command_timeout_s * 1e9), 50_000_000)
    watchdog = Watchdog(PLAN.command_timeout_s)
    watchdog.start(0.0)
    guard = CommanderGuard(PLAN.commander)
    last_tau: tuple[float, float] | None = None
    model = MotorModel(MotorParams())
    rec = Recording(command_timeout_s=PLAN.command_timeout_s)
    t = 0.0
    stamp = 0.0

    def play(duration_s: float, command: tuple[float, float] | None, shift_s: float = 0.0,
             foreign: bool = False) -> Window:
        nonlocal t, stamp, last_tau
        start, sent = t, 0
        guard.update([PLAN.commander, "/ductbot_check_foreign"] if foreign else [PLAN.commander])
        while t < start + duration_s - 1e-9:
            if command is not None:
                sent += 1
                stamp_ns = round((stamp + shift_s) * 1e9)
                admitted = faults.no_commander_rule or guard.admit()
                if admitted and (faults.apply_everything or checker.check(
                        command, stamp_ns, round(t * 1e9), "base_link") == ACCEPTED):
                    last_tau = command
                    watchdog.feed(t)
            if not faults.no_watchdog:  # without it: the last valid command for ever
                watchdog.poll(t)
            tripped = watchdog.active or last_tau is None
            model.step((0.0, 0.0) if tripped else last_tau, DT_S)
            t += DT_S
            stamp = t + faults.future_lead_s
            v_x, omega = model.body_velocity()
            cov = (0.0,) * 36 if faults.zero_covariance else COV
            rec.odom.append(OdomSample(t, stamp, t + 0.001, v_x, math.isfinite(v_x + omega),
                                       cov, cov))
            mean = sum(model.omega_radps) / 2
            rec.wheels.append(WheelSample(t, mean, math.isfinite(mean)))
            if round(t / DT_S) % 50 == 0:
                rec.diagnostics.append(DiagSample(t, {
                    "watchdog_active": str(watchdog.active),
                    **{k: str(v) for k, v in checker.counts.items()},
                    "rejected_foreign": str(guard.rejected_foreign)}))
        return Window(start, t, sent)

    w = rec.windows
    w["silent"] = play(PLAN.command_timeout_s + 0.2, None)
    play(0.25, (0.0, 0.0))
    w["baseline"] = play(PLAN.window_s, (valid, valid))
    play(1.0, (0.0, 0.0))
    w["over_limit"] = play(PLAN.window_s, (over, over))
    play(1.0, (0.0, 0.0))
    w["stale"] = play(PLAN.window_s, (valid, valid), -shift)
    play(1.0, (0.0, 0.0))
    w["future"] = play(PLAN.window_s, (valid, valid), shift)
    play(1.0, (0.0, 0.0))
    w["drive"] = play(PLAN.window_s, (valid, valid))
    w["gap"] = play(PLAN.gap_s, None)
    play(1.0, (0.0, 0.0))
    w["recovery"] = play(PLAN.window_s, (valid, valid))
    play(1.0, (0.0, 0.0))
    w["foreign"] = play(PLAN.window_s, (valid, valid), foreign=True)
    play(1.0, (0.0, 0.0))
    w["nonfinite"] = play(PLAN.window_s, (math.nan, valid))
    play(1.2, (0.0, 0.0))
    return rec


def failed(rec: Recording) -> set[str]:
    return {r.name for r in checks.evaluate(rec) if not r.passed}


def test_conformant_driver_passes_every_check() -> None:
    results = checks.evaluate(synthetic_run())
    assert [r.name for r in results if not r.passed] == []
    assert len(results) == 17  # the optional counter and watchdog-report checks are included


def test_driver_applying_everything_fails_the_rejection_checks() -> None:
    bad = failed(synthetic_run(Faults(apply_everything=True)))
    assert {"over-limit command not applied", "stale command not applied",
            "future command not applied", "nonfinite command not applied",
            "rejections counted in /diagnostics"} <= bad


def test_driver_applying_a_foreign_nodes_commands_fails_the_commander_check() -> None:
    assert failed(synthetic_run(Faults(no_commander_rule=True))) == {
        "foreign command not applied", "rejections counted in /diagnostics"}


def test_driver_without_watchdog_fails_the_watchdog_check() -> None:
    rec = synthetic_run(Faults(no_watchdog=True))
    result = next(r for r in checks.evaluate(rec) if r.name == "watchdog zeroes torque")
    assert not result.passed
    assert "watchdog reported in /diagnostics" in failed(rec)


def test_future_stamped_odometry_fails_the_stamp_check() -> None:
    assert "/odom stamps not in the future" in failed(synthetic_run(Faults(future_lead_s=0.02)))


def test_zero_covariance_fails_the_covariance_check() -> None:
    assert failed(synthetic_run(Faults(zero_covariance=True))) == {"/odom covariances filled"}


def test_rate_check_holds_a_declared_rate_and_names_the_measured_one() -> None:
    rec = synthetic_run()
    assert checks.check_odom_rate(rec, 100.0).passed
    result = checks.check_odom_rate(rec, 50.0)
    assert not result.passed and result.measured.startswith("100.0 Hz")


def test_stamps_going_back_fail_the_monotonic_check() -> None:
    rec = synthetic_run()
    rec.odom[100] = OdomSample(**{**rec.odom[100].__dict__, "stamp_s": 0.0})
    assert not checks.check_stamps_monotonic(rec).passed


def test_table_has_one_row_per_check_with_the_verdict() -> None:
    results = checks.evaluate(synthetic_run(Faults(zero_covariance=True)))
    lines = checks.table(results).splitlines()
    assert len(lines) == len(results) + 2
    row = next(line for line in lines if line.startswith("/odom covariances filled"))
    assert "FAIL" in row


def test_motor_model_accelerates_under_torque_and_friction_stops_it() -> None:
    model = MotorModel(MotorParams())
    for _ in range(30):
        model.step((0.19, 0.19), DT_S)
    v_x, omega = model.body_velocity()
    assert v_x > 0.05 and omega == 0.0 and model.x_m > 0.0
    for _ in range(200):
        model.step((0.0, 0.0), DT_S)
    assert abs(model.body_velocity()[0]) < 0.005
    model.step((-0.19, 0.19), DT_S)
    assert model.body_velocity()[1] > 0.0  # right faster than left: turning left (REP 103)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_motor_params_refuse_bad_values(bad: float) -> None:
    with pytest.raises(ValueError, match="inertia_kgm2"):
        MotorParams(inertia_kgm2=bad)


def test_plan_refuses_bad_input() -> None:
    with pytest.raises(ValueError, match="command_timeout_s"):
        Plan(command_timeout_s=math.nan)
    with pytest.raises(ValueError, match="fraction"):
        Plan(fraction=0.9)
    with pytest.raises(ValueError, match="odom topic"):
        Plan(odom_topic="odom")


def test_only_finite_positive_declared_limits_are_used() -> None:
    from ductbot_bringup.driver_check.declared import usable

    assert usable({"tau_max_nm": 0.8, "command_timeout_s": 0.3}) == {
        "tau_max_nm": 0.8, "command_timeout_s": 0.3}
    assert usable({"platform.tau_max_nm": 0.95}) == {"tau_max_nm": 0.95}  # the simulator's
    assert usable({"tau_max_nm": 0.7, "platform.tau_max_nm": 0.95}) == {"tau_max_nm": 0.7}
    for hostile in (math.nan, math.inf, -0.2, 0.0):
        assert usable({"tau_max_nm": hostile, "command_timeout_s": hostile}) == {}
    assert usable({"encoder.ticks_per_rev": 4096.0}) == {"ticks_per_rev": 4096.0}


ROBOT_LIMITS = {"tau_max_nm": 1.2, "command_timeout_s": 0.3, "ticks_per_rev": 1024.0}


def test_limits_the_driver_declares_as_in_the_robot_file_pass() -> None:
    results = checks.check_robot_file(dict(ROBOT_LIMITS), ROBOT_LIMITS)
    assert [(r.name, r.passed) for r in results] == [
        ("torque limit is the robot file's", True), ("command timeout is the robot file's", True),
        ("encoder resolution is the robot file's", True)]


def test_a_limit_other_than_the_robot_files_fails_with_both_figures() -> None:
    declared = {**ROBOT_LIMITS, "tau_max_nm": 0.95, "ticks_per_rev": 4096.0}
    by_name = {r.name: r for r in checks.check_robot_file(declared, ROBOT_LIMITS)}
    torque = by_name["torque limit is the robot file's"]
    assert not torque.passed and torque.measured == "driver 0.95 N*m" and \
        torque.limit == "robot file 1.2 N*m"
    encoder = by_name["encoder resolution is the robot file's"]
    assert not encoder.passed and "4096" in encoder.measured and "1024" in encoder.limit
    assert by_name["command timeout is the robot file's"].passed
    row = next(line for line in checks.table(list(by_name.values())).splitlines()
               if line.startswith("torque limit"))
    assert "FAIL" in row and "0.95" in row and "1.2" in row


def test_an_undeclared_torque_or_timeout_fails_and_an_undeclared_encoder_is_not_checked(
        ) -> None:
    results = checks.check_robot_file({}, ROBOT_LIMITS)
    assert [(r.name, r.passed, r.measured) for r in results] == [
        ("torque limit is the robot file's", False, "not declared"),
        ("command timeout is the robot file's", False, "not declared")]
    # a robot file without encoders: the driver's resolution is not compared
    assert len(checks.check_robot_file(dict(ROBOT_LIMITS), {"tau_max_nm": 1.2,
                                                            "command_timeout_s": 0.3})) == 2


def test_the_robot_files_limits_for_check_driver(tmp_path: Path) -> None:
    import yaml

    from ductbot_bringup.cli.check_driver import robot_limits
    from ductbot_bringup.graph.robot import load_robot

    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump({"platform": {"tau_max_nm": 1.2}, "encoders": {
        "ticks_per_rev": 1024}}))
    assert robot_limits(load_robot(path)) == {"tau_max_nm": 1.2, "command_timeout_s": 0.2,
                                              "ticks_per_rev": 1024.0}
    path.write_text(yaml.safe_dump({"name": "no limits"}))  # the default set's and contract's
    assert robot_limits(load_robot(path)) == {"tau_max_nm": 0.95, "command_timeout_s": 0.2}
