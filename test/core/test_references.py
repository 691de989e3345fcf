"""Reference trajectories: analytic derivatives, tangency, segments, clamping, factory."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ductbot_control.core.duct_path import N_PATH_HEAD, SEGMENT_STRIDE
from ductbot_control.core.references import (
    DuctPathReference,
    LineReference,
    PaperSineReference,
    make_reference,
)

H = 1e-4  # finite-difference step [s]

DUCT_SPEC = {
    "type": "duct_path",
    "segments": [
        {"line": 1.0},
        {"arc": {"radius_m": 0.5, "angle_rad": math.pi / 2}},
        {"line": 0.5},
        {"arc": {"radius_m": 0.4, "angle_rad": -math.pi / 3}},
    ],
    "speed_mps": 0.05,
    "x0_m": 0.1,
    "y0_m": -0.2,
    "yaw0_rad": 0.3,
}


def _refs() -> dict[str, object]:
    return {
        "paper_sine": PaperSineReference(v_r_mps=0.05, amplitude_m=0.2, f=1.0, y0_m=0.01),
        "fast_sine": PaperSineReference(v_r_mps=0.1, amplitude_m=0.3, f=7.0),
        "line": LineReference(x0_m=1.0, y0_m=2.0, yaw_rad=2.0, speed_mps=0.07, t0_s=1.0),
        "duct_path": make_reference(DUCT_SPEC),
        "duct_path_eased": make_reference(
            {**DUCT_SPEC, "segments": [*DUCT_SPEC["segments"], {"line": 0.5}],  # type: ignore[misc]
             "transition_m": 0.3}),
    }


def _times_away_from_joints(name: str) -> np.ndarray:
    t = np.linspace(1.5, 70.0, 157)
    if name.startswith("duct_path"):
        ref = _refs()[name]
        assert isinstance(ref, DuctPathReference)
        # segment starts of the path as traversed (the eased one has more segments)
        starts_m = ref.row()[N_PATH_HEAD::SEGMENT_STRIDE]
        joints = np.r_[starts_m[1:], ref.length_m] / ref.speed_mps
        t = t[np.min(np.abs(t[:, None] - joints[None, :]), axis=1) > 10 * H]
    return t


@pytest.mark.parametrize("name", ["paper_sine", "fast_sine", "line", "duct_path",
                                  "duct_path_eased"])
def test_derivatives_match_finite_differences(name: str) -> None:
    ref = _refs()[name]
    t = _times_away_from_joints(name)
    s, sp, sm = ref.sample(t), ref.sample(t + H), ref.sample(t - H)  # type: ignore[attr-defined]

    def fd(field: str) -> np.ndarray:
        return (getattr(sp, field) - getattr(sm, field)) / (2 * H)

    # heading tangent to the path, path speed = |velocity|
    assert_allclose(fd("x_m"), s.v_mps * np.cos(s.yaw_rad), atol=1e-8)
    assert_allclose(fd("y_m"), s.v_mps * np.sin(s.yaw_rad), atol=1e-8)
    assert_allclose(fd("yaw_rad"), s.omega_radps, atol=1e-7)
    assert_allclose(fd("v_mps"), s.v_dot_mps2, atol=1e-7)
    assert_allclose(fd("omega_radps"), s.omega_dot_radps2, atol=1e-7)


def test_paper_sine_geometry() -> None:
    ref = PaperSineReference()  # v_r = 0.05, A = 0.2, f = 1 -> 60 s period
    t = np.linspace(0.0, 120.0, 2401)
    s = ref.sample(t)
    assert_allclose(s.x_m, 0.05 * t)
    assert_allclose(ref.sample(60.0).y_m, 0.0, atol=1e-12)
    assert_allclose(ref.sample(15.0).y_m, 0.2)
    # v_r is the x-speed; the path speed is larger where the sine is steep
    assert np.all(s.v_mps >= 0.05 - 1e-15)
    assert_allclose(ref.sample(15.0).v_mps, 0.05)
    w = 2 * math.pi / 60
    assert_allclose(ref.sample(0.0).v_mps, math.hypot(0.05, 0.2 * w))


def test_vectorised_sampling_equals_scalar_sampling() -> None:
    for ref in _refs().values():
        t = np.array([[0.0, 3.0], [25.0, 80.0]])
        batch = ref.sample(t)  # type: ignore[attr-defined]
        for idx in np.ndindex(t.shape):
            single = ref.sample(float(t[idx]))  # type: ignore[attr-defined]
            for field in ("x_m", "y_m", "yaw_rad", "v_mps", "omega_radps"):
                assert getattr(batch, field).shape == t.shape
                assert_allclose(getattr(batch, field)[idx], getattr(single, field))


def test_line_waits_before_start_time() -> None:
    ref = LineReference(x0_m=1.0, y0_m=2.0, yaw_rad=math.pi / 2, speed_mps=0.1, t0_s=5.0)
    before, after = ref.sample(2.0), ref.sample(15.0)
    assert_allclose([before.x_m, before.y_m, before.v_mps], [1.0, 2.0, 0.0])
    assert_allclose([after.x_m, after.y_m, after.v_mps], [1.0, 3.0, 0.1], atol=1e-12)


def test_duct_path_segments_and_clamping() -> None:
    ref = make_reference(
        {
            "type": "duct_path",
            "segments": [{"line": 1.0}, {"arc": {"radius_m": 0.5, "angle_rad": math.pi / 2}}],
            "speed_mps": 0.05,
        }
    )
    assert isinstance(ref, DuctPathReference)
    t_line_end = 1.0 / 0.05
    t_end = ref.duration_s
    assert_allclose(t_end, (1.0 + 0.5 * math.pi / 2) / 0.05)
    mid_line, mid_arc = ref.sample(10.0), ref.sample(t_line_end + 5.0)
    assert_allclose([mid_line.x_m, mid_line.y_m, mid_line.omega_radps], [0.5, 0.0, 0.0])
    assert_allclose(mid_arc.omega_radps, 0.05 / 0.5)  # left turn: ω = v / R
    # the arc is centred at (1, 0.5): every arc point is R from the centre
    assert_allclose(math.hypot(mid_arc.x_m - 1.0, mid_arc.y_m - 0.5), 0.5)
    end = ref.sample(t_end + 100.0)
    assert_allclose([end.x_m, end.y_m, end.yaw_rad], [1.5, 0.5, math.pi / 2], atol=1e-12)
    assert_allclose([end.v_mps, end.omega_radps], [0.0, 0.0])
    # continuous position across the line/arc joint
    a, b = ref.sample(t_line_end - 1e-9), ref.sample(t_line_end + 1e-9)
    assert_allclose([a.x_m, a.y_m], [b.x_m, b.y_m], atol=1e-9)


def test_right_turn_arc_has_negative_yaw_rate() -> None:
    ref = make_reference(
        {"type": "duct_path", "segments": [{"arc": {"radius_m": 0.2, "angle_rad": -1.0}}]}
    )
    s = ref.sample(1.0)
    assert s.omega_radps < 0.0
    assert s.y_m < 0.0


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ({"type": "spiral"}, "spiral"),
        ({"type": "paper_sine", "speed": 0.1}, "speed"),
        ({"v_r_mps": 0.1}, "type"),
        ({"type": "line", "speed_mps": -1.0}, "speed_mps"),
        ({"type": "paper_sine", "v_r_mps": 0.0}, "v_r_mps"),
        ({"type": "duct_path", "segments": [{"curve": 1.0}]}, "curve"),
        ({"type": "duct_path", "segments": [{"arc": {"radius_m": 1.0}}]}, "angle_rad"),
        (
            {"type": "duct_path", "segments": [{"arc": {"radius_m": 1, "angle_rad": 1, "z": 0}}]},
            "z",
        ),
        ({"type": "duct_path", "segments": [{"line": -1.0}]}, "length_m"),
        ({"type": "duct_path", "segments": []}, "segments"),
        ({"type": "duct_path"}, "segments"),
    ],
)
def test_make_reference_rejects_bad_specs(spec: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make_reference(spec)


def test_non_finite_time_rejected() -> None:
    with pytest.raises(ValueError, match="t_s"):
        PaperSineReference().sample(np.array([0.0, np.nan]))
