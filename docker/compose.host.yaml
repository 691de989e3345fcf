# The ductbot graph as one container per node on the HOST network, image ductbot:pypi
# (docker/Dockerfile.pypi). No bridge network is created: every service has network_mode: host,
# so the containers share the host's loopback and LOCALHOST discovery keeps DDS on it. Use this
# on a robot next to its driver, and on the shared development machines (there never compose.yaml,
# whose bridge network is not allowed). Where `docker compose` exists:
#   ROS_DOMAIN_ID=7 docker compose -f docker/compose.host.yaml up
# Where it does not (Debian's docker.io), docker/compose_host.py runs the same services:
#   docker/compose_host.py up --domain-id 7  ...  docker/compose_host.py down
name: ductbot-host

x-node: &node
  image: ${DUCTBOT_IMAGE:-ductbot:pypi}
  network_mode: host
  # Fast DDS talks to processes on the same host through shared memory (/dev/shm): the nodes and
  # the host's tools must share it, or they discover each other and then exchange no data.
  ipc: host
  environment:
    ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
    ROS_DOMAIN_ID: ${ROS_DOMAIN_ID:-0}

services:
  sim:
    <<: *node
    # A wall-clock timer (realtime): lockstep is for `ductbot run`, which owns the start.
    command: [node, ductbot_sim, platform_sim, --ros-args,
              --params-file, /ws/install/ductbot_sim/share/ductbot_sim/config/platform_sim.yaml,
              -p, "time_mode:=realtime"]

  controller:
    <<: *node
    depends_on: [sim]
    command: [node, ductbot_control, tracking_controller, --ros-args,
              --params-file,
              /ws/install/ductbot_control/share/ductbot_control/config/tracking_controller.yaml]

  reference:
    <<: *node
    depends_on: [sim]
    # On the simulator's /clock: the reference's t = 0 is sim time 0, as the odometry's stamps.
    # Next to a real driver (no /clock) drop this override: t = 0 is then the node's start.
    command: [node, ductbot_control, reference_publisher, --ros-args,
              --params-file,
              /ws/install/ductbot_control/share/ductbot_control/config/reference_publisher.yaml,
              -p, "state_trigger:=clock"]
