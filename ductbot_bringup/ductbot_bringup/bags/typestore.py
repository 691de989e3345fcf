"""rosbags type store for ductbot bags: ROS 2 Jazzy types plus ductbot_msgs. ROS-free."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

SOURCE_MSG_DIR = Path(__file__).resolve().parents[2] / "ductbot_msgs" / "msg"


def ductbot_msg_dir() -> Path:
    """The installed ductbot_msgs/msg directory (ament index), else the source tree's."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        return SOURCE_MSG_DIR
    try:
        return Path(get_package_share_directory("ductbot_msgs")) / "msg"
    except (PackageNotFoundError, KeyError, ValueError):
        return SOURCE_MSG_DIR


@lru_cache(maxsize=1)
def ductbot_typestore() -> Typestore:
    """A Jazzy type store with every ductbot_msgs type registered from its .msg file."""
    store = get_typestore(Stores.ROS2_JAZZY)
    msg_dir = ductbot_msg_dir()
    files = sorted(msg_dir.glob("*.msg"))
    if not files:
        raise FileNotFoundError(f"no ductbot_msgs .msg files in {msg_dir}")
    types = {}
    for path in files:
        types.update(get_types_from_msg(path.read_text(), f"ductbot_msgs/msg/{path.stem}"))
    store.register(types)
    return store


def starts_with_stamp(store: Typestore, type_name: str) -> bool:
    """True if a message of ``type_name`` starts with a Header or a Time (its stamp is first)."""
    fields = store.fielddefs[type_name][1]
    if not fields:
        return False
    first_type = fields[0][1]
    # ('std_msgs/msg/Header' | 'builtin_interfaces/msg/Time') as a named-type field
    return first_type[0].name == "NAME" and first_type[1] in (
        "std_msgs/msg/Header", "builtin_interfaces/msg/Time")
