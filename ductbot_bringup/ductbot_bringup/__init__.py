"""ductbot_bringup: everything around the nodes: bags, the offline engine, the graph, the CLI.

Sub-packages (docs/architecture.md has who may import whom):
``offline`` scenario files, the offline runner, series and metrics (ROS-free);
``bags`` rosbag2 MCAP writing, recording, reading, replay and recovery;
``graph`` ``ductbot run``: scenario -> node parameters, processes, readiness, shutdown;
``reports`` analysis reports; ``studies`` regenerated studies; ``bench`` benchmarks;
``cli`` the ``ductbot`` command, one module per verb.
"""
