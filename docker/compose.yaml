# The ductbot graph as one container per node (docker/README.md). From the repository root:
#   docker compose -f docker/compose.yaml up --build                  # sim + controller + reference
#   docker compose -f docker/compose.yaml --profile record up         # ... + the MCAP recorder
# The nodes talk DDS over the private bridge network `ros`: discovery must reach the other
# containers, so ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET here (the subnet is the compose network,
# not the host's LAN). Outside compose, and always on the shared development machines, keep
# LOCALHOST (the image's default).
name: ductbot

x-node: &node
  image: ductbot:jazzy
  build:
    context: ..
    dockerfile: docker/Dockerfile
  init: true
  networks: [ros]
  environment:
    ROS_AUTOMATIC_DISCOVERY_RANGE: SUBNET
    ROS_DOMAIN_ID: ${ROS_DOMAIN_ID:-0}

services:
  sim:
    <<: *node
    # The simulator steps on a wall-clock timer (realtime): lockstep is for one-host runs of
    # `ductbot run`, where the bringup counts subscribers and owns the start.
    command: [ros2, run, ductbot_sim, platform_sim, --ros-args,
              --params-file, /ws/install/ductbot_sim/share/ductbot_sim/config/platform_sim.yaml,
              -p, "time_mode:=realtime"]

  controller:
    <<: *node
    depends_on: [sim]
    command: [ros2, run, ductbot_control, tracking_controller, --ros-args,
              --params-file,
              /ws/install/ductbot_control/share/ductbot_control/config/tracking_controller.yaml]

  reference:
    <<: *node
    depends_on: [sim]
    # On the simulator's /clock: the reference's t = 0 is sim time 0, as the odometry's stamps.
    command: [ros2, run, ductbot_control, reference_publisher, --ros-args,
              --params-file,
              /ws/install/ductbot_control/share/ductbot_control/config/reference_publisher.yaml,
              -p, "state_trigger:=clock"]

  recorder:
    <<: *node
    profiles: [record]
    depends_on: [sim, controller, reference]
    volumes: [bags:/data/bags]
    # A new bag directory per start ($$ escapes compose's own interpolation).
    command: [bash, -c,
              "exec ros2 run ductbot_bringup recorder --out /data/bags/$$(date -u +%Y%m%dT%H%M%SZ)"]

networks:
  ros:
    driver: bridge

volumes:
  bags: {}
