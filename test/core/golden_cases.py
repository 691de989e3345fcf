"""Golden closed-loop series of the shipped scenarios (regression of the compiled core).

``CASES`` names each golden run: a shipped scenario shortened to ``DURATION_S`` plus overrides,
so both plant fidelities and both controllers (and the estimated ICR_x) are covered. The
series were recorded with the numpy/Python-float core that the compiled kernels replaced
(commit 5916e7e; the wheel-speed columns were renamed omega_w_L/R_radps -> omega_L/R_radps
afterwards, values unchanged), before the gain sets existed: every case runs the paper's laws
(``controller.gain_set=paper_read``, the disturbance extension off), so the goldens also pin
"extension off = the laws as before"; ``python test/core/golden_cases.py`` records them
again with the current core (only do that after an intended change of the equations, and
say why in the commit).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"
DURATION_S = 5.0
# the goldens were recorded on the true pose: the product scenarios (feedback: localizer) pinned
CASES: dict[str, tuple[str, tuple[str, ...]]] = {
    "default": ("default", ("feedback=truth",)),
    "duct_bend": ("duct_bend", ("feedback=truth",)),
    "paper_backstepping_40n": ("paper_backstepping_40n", ()),
    "paper_pd_backstepping_40n": ("paper_pd_backstepping_40n", ()),
    "rigid_default": ("rigid_default", ()),
    "straight_no_brush": ("straight_no_brush", ()),
    "rigid_backstepping": ("rigid_default", ("controller.type=backstepping",)),
    "default_icr_estimated": ("default", ("feedback=truth", "controller.icr_x_mode=estimated",
                                          "reference.amplitude_m=0.4", "reference.f=6.0")),
}


# columns renamed since the goldens were recorded (f54b6dd: one name for the wheel speeds)
RENAMED = {"omega_w_L_radps": "omega_L_radps", "omega_w_R_radps": "omega_R_radps"}


def golden_path(case: str) -> Path:
    return GOLDEN_DIR / f"{case}.npz"


def load_golden(case: str) -> dict[str, np.ndarray]:
    """The golden series of ``case`` under the current column names."""
    with np.load(golden_path(case)) as data:
        return {RENAMED.get(name, name): data[name] for name in data.files}


def scenario_of(case: str):  # type: ignore[no-untyped-def]
    from ductbot_bringup.offline.scenario import load_scenario

    name, overrides = CASES[case]
    return load_scenario(name, [f"duration_s={DURATION_S}", "controller.gain_set=paper_read",
                                *overrides])


def record() -> None:
    from ductbot_bringup.offline.runner import run_scenario

    GOLDEN_DIR.mkdir(exist_ok=True)
    for case in CASES:
        series = run_scenario(scenario_of(case)).series
        np.savez_compressed(golden_path(case), **series)
        print(f"{golden_path(case)}: {len(series['t_s'])} rows, {len(series)} columns")


if __name__ == "__main__":
    sys.exit(record())
