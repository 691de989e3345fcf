"""Throwaway bag writer for the SIGKILL recovery tests (ROS-free, rosbags' Writer).

usage: bag_writer_peer.py BAG_DIR CHUNKS PER_CHUNK [mcap|sqlite3]
Writes Odometry messages i = 0, 1, ... (pose.position.x = i, log time = (i + 1) ms) on /odom,
making every PER_CHUNK messages durable (MCAP: closes and flushes the chunk, as a recorder's
periodic flush does; sqlite3: commits the transaction, as rosbag2's sqlite3 writer does),
CHUNKS times; then writes PER_CHUNK // 2 more that are not durable yet, prints
``READY <n durable>`` and blocks on stdin until it is killed. It never finalises the bag.
"""

from __future__ import annotations

import sys
from pathlib import Path

from bag_samples import odom, reliable, typestore
from rosbags.rosbag2 import StoragePlugin, Writer


def main() -> None:
    bag, chunks, per_chunk = Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
    sqlite = len(sys.argv) > 4 and sys.argv[4] == "sqlite3"
    store = typestore()
    writer = Writer(bag, version=9,
                    storage_plugin=StoragePlugin.SQLITE3 if sqlite else StoragePlugin.MCAP)
    writer.open()
    conn = writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=store,
                                 offered_qos_profiles=[reliable()])
    row = {"x_m": 0.0, "y_m": 0.0, "yaw_rad": 0.0, "v_x_mps": 0.0, "v_y_mps": 0.0,
           "omega_radps": 0.0}
    storage = writer.storage
    assert storage is not None
    for i in range(chunks * per_chunk + per_chunk // 2):
        t_ns = (i + 1) * 1_000_000
        msg = odom(store, t_ns, {**row, "x_m": float(i)})
        writer.write(conn, t_ns, bytes(store.serialize_cdr(msg, "nav_msgs/msg/Odometry")))
        if (i + 1) % per_chunk == 0:
            if sqlite:
                storage.conn.commit()  # type: ignore[attr-defined]
            else:
                storage.close_chunk()  # type: ignore[attr-defined]
                storage.bio.flush()  # type: ignore[attr-defined]
    print(f"READY {chunks * per_chunk}", flush=True)
    sys.stdin.read()


if __name__ == "__main__":
    main()
