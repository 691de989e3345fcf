"""Deliberately broken motor drivers for test_check_driver.py: the template with one fault.

``python broken_drivers.py FAULT`` with FAULT one of:
- ``applies_nan``: applies every command unchecked (NaN, over-limit, stale, future);
- ``no_watchdog``: validates commands but holds the last valid one for ever;
- ``future_stamps``: stamps its odometry 0.5 s ahead of the clock.
"""

from __future__ import annotations

import sys

from ductbot_control.ros.lifecycle import run_node
from ductbot_msgs.msg import WheelTorques
from ductbot_sim.core.command_gate import Watchdog
from ductbot_sim.template_driver_node import TemplateDriver

FUTURE_LEAD_NS = 500_000_000


class NoWatchdog(Watchdog):
    def poll(self, now_s: float) -> bool:
        return False


class BrokenDriver(TemplateDriver):
    def __init__(self, fault: str) -> None:
        super().__init__(f"broken_driver_{fault}")
        self.fault = fault
        if fault == "no_watchdog":
            self.watchdog = NoWatchdog(self.cfg.command_timeout_s)

    def _on_command(self, msg: WheelTorques) -> None:
        if self.fault == "applies_nan":
            self.last_tau = (msg.left_nm, msg.right_nm)
            self.watchdog.feed(self.now_s())
        else:
            super()._on_command(msg)

    def measurement_stamp_ns(self) -> int:
        lead = FUTURE_LEAD_NS if self.fault == "future_stamps" else 0
        return super().measurement_stamp_ns() + lead


FAULTS = ("applies_nan", "no_watchdog", "future_stamps")

if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] not in FAULTS:
        print(f"usage: broken_drivers.py {{{','.join(FAULTS)}}}", file=sys.stderr)
        sys.exit(2)
    fault = sys.argv[1]
    run_node(lambda: BrokenDriver(fault), f"broken_driver_{fault}", sys.argv[2:])
