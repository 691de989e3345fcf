"""The nodes' compiled kernels, loaded (or compiled, with the one-line message) before a graph
starts: a node that compiles at start-up on a cold cache can take longer than the bringup's
stall timeout on a loaded 2-core machine. ``python -m ductbot_bringup.graph.kernels`` does the
same (scripts/setup.sh runs it, so the first run finds a warm cache)."""

from __future__ import annotations

import importlib

from ductbot_control.core import jit

# every core module whose kernels a node loads at start-up (each registers its warm-up)
NODE_KERNEL_MODULES = (
    "ductbot_control.core.control_law",
    "ductbot_control.core.localizer",
    "ductbot_sim.core.duct",
    "ductbot_sim.core.plant",
    "ductbot_sim.core.sensors",
)


def warm_node_kernels() -> list[str]:
    """Load (or compile) every warm-up of :data:`NODE_KERNEL_MODULES`; returns their names."""
    for name in NODE_KERNEL_MODULES:
        importlib.import_module(name)
    return jit.warm_up_all()


if __name__ == "__main__":
    warm_node_kernels()
