"""``reference.start``: where the graph places a reference, and :func:`anchor_spec`, the move
that places it at the robot. ROS-free.

- ``origin`` (default): the spec's own pose at t = 0, in ``odom``;
- ``at_robot``: at the robot's pose at t = 0. Next to a driver the tracking controller anchors
  it at the first odometry it answers (that sample's stamp becomes t = 0) and publishes the
  anchor; offline and in the simulator it is anchored at the scenario's initial pose at
  t = 0 before anything runs (so ``ductbot simulate`` and the lockstep graph stay equal);
- ``anchored``: a spec so placed (what /reference/trajectory carries afterwards).

References
----------
.. [1] "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
   Platforms", Eq. (15)-(16): the tracking errors this move sets to zero at t = 0.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ductbot_control.core.references import START_MODES, make_reference

# the parameter that turns each type's path (its heading at t = 0 is set through it)
_HEADING_KEY = {"paper_sine": "yaw0_rad", "line": "yaw_rad", "duct_path": "yaw0_rad"}


def reference_start(spec: Mapping[str, Any]) -> str:
    """``spec["start"]`` (default ``origin``); ValueError unless one of :data:`START_MODES`."""
    start = spec.get("start", "origin")
    if start not in START_MODES:
        raise ValueError(f"reference start must be one of {START_MODES}, got {start!r}")
    return str(start)


def anchor_spec(spec: Mapping[str, Any], x_m: float, y_m: float, yaw_rad: float
                ) -> dict[str, Any]:
    """``spec`` moved rigidly so that its pose at t = 0 is the robot's (x, y, yaw); marked
    ``start: anchored``.

    .. math::

        p_r'(t) = [x, y] + R(ψ - φ_r(0)) (p_r(t) - p_r(0)),    φ_r'(t) = φ_r(t) + ψ - φ_r(0)

    Every type starts at its (x0, y0) and turns with one heading parameter, so the move is
    exact in the type's own parameters: x0 = x, y0 = y and the heading parameter + (ψ - φ_r(0)).
    Speeds, yaw rates and their derivatives are unchanged (a rigid motion). Interpretation:
    "the reference's pose" is its position *and tangent* at t = 0, so the initial tracking
    error is zero; a ``paper_sine`` then runs along an axis turned by -atan(A Ω / v_r)
    (-22.7° for the paper's values) from the robot's heading.

    Parameters
    ----------
    spec : mapping
        A :func:`make_reference` spec.
    x_m, y_m : float
        Robot CM position in ``odom`` [m].
    yaw_rad : float
        Robot heading ψ [rad].

    Returns
    -------
    dict
        The anchored spec (``make_reference`` builds it).
    """
    for name, value in (("x_m", x_m), ("y_m", y_m), ("yaw_rad", yaw_rad)):
        if not math.isfinite(value):
            raise ValueError(f"anchor {name} must be finite, got {value!r}")
    kind = str(spec.get("type"))
    heading = _HEADING_KEY.get(kind)
    if heading is None:
        raise ValueError(f"unknown reference type {kind!r} (expected paper_sine, line, duct_path)")
    yaw_at_start = float(make_reference(spec).sample(0.0).yaw_rad)
    out = dict(spec)
    out.update({"x0_m": float(x_m), "y0_m": float(y_m), "start": "anchored",
                heading: float(spec.get(heading, 0.0)) + float(yaw_rad) - yaw_at_start})
    return out
