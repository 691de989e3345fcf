<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS defaults for the ductbot processes (graph/processes.py ros_environment sets
     FASTRTPS_DEFAULT_PROFILES_FILE to this file unless it is already set). ROS QoS still
     decides reliability, durability, history and depth (RMW_FASTRTPS_USE_QOS_FROM_XML unset).
     heartbeatPeriod: Fast DDS's default is 3 s, and a reliable reader acknowledges only on a
     heartbeat, so a node's last message on a slow topic (/diagnostics, 1 Hz) was acknowledged
     up to 3 s later and each node's orderly stop waited its 2 s ack timeout for it (0.1 s:
     acknowledged within 0.1 s; a writer sends periodic heartbeats only while it holds
     unacknowledged samples). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="ductbot_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
