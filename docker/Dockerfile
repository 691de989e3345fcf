# ductbot on a full ROS 2 Jazzy install (Ubuntu 24.04, Python 3.12).
#   docker build -f docker/Dockerfile -t ductbot:jazzy .     (from the repository root)
#   docker run --rm ductbot:jazzy default --duration 10      (= ductbot run default --duration 10)
# The apt list below is checked against the package.xml files by test/test_docker_consistency.py:
# one line per Debian package; every rosdep key of a package.xml (depend, build_depend,
# buildtool_depend, exec_depend; test_depend is not installed) maps to one line here.
# ros-jazzy-* packages that no package.xml asks for must be declared as
#   # extra: <debian-package> -- <reason>
FROM ros:jazzy-ros-base

SHELL ["/bin/bash", "-o", "pipefail", "-c"]

# extra: ros-jazzy-ros2run -- `ros2 run` is how the entrypoint and compose.yaml start every executable
# extra: ros-jazzy-rosbag2-storage-mcap -- `ros2 bag info|play` on the recorder's MCAP bags inside the image
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
    ros-jazzy-ament-cmake \
    ros-jazzy-ament-index-python \
    ros-jazzy-builtin-interfaces \
    ros-jazzy-diagnostic-msgs \
    ros-jazzy-geometry-msgs \
    ros-jazzy-nav-msgs \
    ros-jazzy-rcl-interfaces \
    ros-jazzy-rclpy \
    ros-jazzy-ros2run \
    ros-jazzy-rosbag2-storage-mcap \
    ros-jazzy-rosgraph-msgs \
    ros-jazzy-rosidl-default-generators \
    ros-jazzy-rosidl-default-runtime \
    ros-jazzy-sensor-msgs \
    ros-jazzy-std-msgs \
    ros-jazzy-tf2-msgs \
    ros-jazzy-visualization-msgs \
    python3-colcon-common-extensions \
    python3-matplotlib \
    python3-numpy \
    python3-pip \
    python3-yaml \
 && rm -rf /var/lib/apt/lists/*

# Bag I/O from PyPI, pinned to requirements.txt: the three packages and all their dependencies
# except numpy, installed as listed (--no-deps) into /usr/local (--ignore-installed: a Debian copy
# of lz4, zstandard or ruamel.yaml, if any, is shadowed instead of uninstalled, which pip cannot
# do on Ubuntu 24.04). numpy stays Debian's python3-numpy (1.26 on 24.04; the venv has 2.4):
# rclpy and the generated message modules are compiled against it.
RUN pip install --no-cache-dir --break-system-packages --no-deps --ignore-installed \
    mcap==1.6.0 \
    mcap-ros2-support==0.6.0 \
    rosbags==0.11.9 \
    apsw==3.54.1.0 \
    backports.zstd==1.8.1 \
    lz4==4.4.5 \
    ruamel.yaml==0.19.1 \
    zstandard==0.26.0 \
 && python3 -c "import mcap.reader, mcap_ros2.decoder, rosbags.highlevel"

WORKDIR /ws
COPY ductbot_msgs src/ductbot_msgs
COPY ductbot_control src/ductbot_control
COPY ductbot_sim src/ductbot_sim
COPY ductbot_bringup src/ductbot_bringup
RUN source /opt/ros/jazzy/setup.bash \
 && colcon build --cmake-args -DBUILD_TESTING=OFF \
 && rm -rf build log \
 && source install/setup.bash \
 && python3 -c "import ductbot_msgs.msg, ductbot_control.core.controller, ductbot_sim.core.plant, ductbot_bringup.cli.main"

COPY docker/entrypoint.sh /entrypoint.sh
RUN chmod 0755 /entrypoint.sh

# Run directories (`ductbot run` writes runs/... relative to the working directory) and bags.
WORKDIR /data
VOLUME /data
ENV ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
ENTRYPOINT ["/entrypoint.sh"]
CMD ["default"]
