"""Print the venv's installed distributions as exact pins (the content of requirements.txt).

``pip freeze`` is not usable here: the ros-jazzy-* wheels carry the egg-info of the ROS Python
packages inside them (rclpy, std_msgs, ...), which pip freeze lists although PyPI has no such
distributions. Only distributions that an installer put there (they have an INSTALLER file)
are real.
"""

from __future__ import annotations

import importlib.metadata as md

HEADER = """\
# Pinned Python environment of the ductbot workspace (ROS 2 Jazzy from the ros-jazzy-* wheels
# on PyPI). Every installed distribution, exact versions; regenerate after changing the venv:
#   .venv/bin/python scripts/lock_requirements.py > requirements.txt"""


def main() -> None:
    pins = {f"{d.metadata['Name']}=={d.version}" for d in md.distributions()
            if d.read_text("INSTALLER") and d.metadata["Name"].lower() != "pip"}
    print(HEADER)
    print("\n".join(sorted(pins, key=str.lower)))


if __name__ == "__main__":
    main()
