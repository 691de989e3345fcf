<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS defaults for the ductbot processes (graph/processes.py ros_environment sets
     FASTRTPS_DEFAULT_PROFILES_FILE to this file unless it is already set). ROS QoS still
     decides reliability, durability, history and depth (RMW_FASTRTPS_USE_QOS_FROM_XML unset).
     heartbeatPeriod: Fast DDS's default is 3 s, and a reliable reader acknowledges only on a
     heartbeat, so a node's last message on a slow topic (/diagnostics, 1 Hz) was acknowledged
     up to 3 s later and each node's orderly stop waited its 2 s ack timeout for it (0.1 s:
     acknowledged within 0.1 s; a writer sends periodic heartbeats only while it holds
     unacknowledged samples).
     Memory (issue 11; measured 2026-12-17 with a keep-all reader holding a 3,000-sample
     backlog of /odom-sized messages, then taking it): the reader's RSS keeps the backlog's
     high-water mark (+3.4 MB, 1.1 kB a sample; reused by the next backlog, never more) with
     every history memory policy: rmw_fastrtps sets PREALLOCATED_WITH_REALLOC on every entity
     and ignores this file's historyMemoryPolicy unless RMW_FASTRTPS_USE_QOS_FROM_XML=1; with
     it, DYNAMIC_REUSABLE kept the same, DYNAMIC frees the samples (glibc keeps the pages
     until malloc_trim) but, in its one trial, 375 of the first 3,000 never arrived.
     Preallocating the writers' histories (resourceLimitsQos allocated_samples = the depth,
     1000; rmw leaves resource limits to this file) cost 3-4 MB per process at start and
     still grew by the same 0.55 MB when a reader stalled (payloads are touched when first
     used). So neither is set here: a backlog's memory (reader pools; a writer's
     unacknowledged samples, at most its depth) is the price of reliable keep-all; what the
     recorder's own transient peaks leave free it hands back (bags/heap.py). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="ductbot_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
