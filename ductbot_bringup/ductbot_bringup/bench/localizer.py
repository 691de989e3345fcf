"""``python -m ductbot_bringup.bench.localizer [--json] [--steps N]``: duct EKF cost.

Feeds the localizer of the ``duct_bend`` map N control periods (100 Hz) of encoder speed and
gyro rate and four staggered 20 Hz rangers (0.8 range readings per period, as in the
simulator), recorded beforehand so that only the localizer is timed. Prints the wall time
per prediction, per range update and per control period (prediction + its readings); the
goal is <= 0.2 ms per update (docs/sensing.md).
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from ductbot_bringup.bench.kinds import add_json_flag, print_result
from ductbot_bringup.offline.scenario import load_scenario
from ductbot_bringup.offline.sensing import ranger_mounts
from ductbot_control.core.duct_map import DuctMap
from ductbot_control.core.localizer import DuctLocalizer, LocalizerParams
from ductbot_sim.core.duct import Duct, UltrasonicSensor, ranges
from ductbot_sim.core.sensors import RangerParams, ranger_layout

GOAL_MS = 0.2


def _inputs(n: int, duct_map: DuctMap, duct: Duct, sensors: tuple[UltrasonicSensor, ...],
            rng: np.random.Generator) -> list[tuple[float, float, list[tuple[int, float]]]]:
    """Encoder speed, gyro rate and (index, range) per period along the centre line."""
    v = 0.05
    out: list[tuple[float, float, list[tuple[int, float]]]] = []
    for k in range(n):
        s = 1.0 + v * 0.01 * k
        pose = np.array(duct_map.to_map(s, 0.01 * math.sin(0.5 * k * 0.01), 0.0))
        i = k % 5
        reading = ([(i, float(ranges(duct, pose, sensors[i:i + 1], rng)[0]))] if i < 4 else [])
        out.append((v, duct_map.curvature(s) * v, reading))
    return out


def measure(steps: int) -> dict[str, float]:
    """Per-call costs [ms] of predict, update_range and one control period."""
    sc = load_scenario("duct_bend")
    duct_map, duct = sc.build_duct_map(), sc.build_duct()
    assert duct_map is not None and duct is not None
    sensors = ranger_layout(RangerParams(), sc.build_platform_params())
    data = _inputs(steps, duct_map, duct, sensors, np.random.default_rng(0))
    loc = DuctLocalizer(duct_map, ranger_mounts(sensors), LocalizerParams(),
                        duct_map.to_map(1.0, 0.0, 0.0))
    t_pred = t_upd = 0.0
    n_upd = 0
    start = time.perf_counter()
    for v, w, readings in data:
        t0 = time.perf_counter()
        loc.predict(0.01, v, w)
        t1 = time.perf_counter()
        for i, r in readings:
            loc.update_range(i, r)
        t2 = time.perf_counter()
        t_pred += t1 - t0
        t_upd += t2 - t1
        n_upd += len(readings)
    total = time.perf_counter() - start
    return {"steps": steps, "range_updates": n_upd,
            "predict_ms": 1e3 * t_pred / steps, "range_update_ms": 1e3 * t_upd / max(n_upd, 1),
            "period_ms": 1e3 * total / steps, "goal_ms": GOAL_MS,
            "accepted": loc.counts["accepted"]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_json_flag(parser)
    parser.add_argument("--steps", type=int, default=6000, help="control periods (default 6000)")
    args = parser.parse_args(argv)
    if args.steps < 1:
        print("bench localizer: --steps must be >= 1", flush=True)
        return 2
    print_result(measure(args.steps), args.json, _lines)
    return 0


def _lines(m: Mapping[str, Any]) -> list[str]:
    return [f"localizer: predict {m['predict_ms']:.4f} ms, range update "
            f"{m['range_update_ms']:.4f} ms, control period {m['period_ms']:.4f} ms "
            f"({m['range_updates']} updates in {m['steps']} periods; goal <= {GOAL_MS} ms "
            f"per update)"]


if __name__ == "__main__":
    raise SystemExit(main())
