"""Bags: the rosbag2 MCAP type store, writer and recorder node, reader, replay and recovery."""
