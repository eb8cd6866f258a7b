<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS defaults for every process of the stack (scripts/env.sh sets FASTRTPS_DEFAULT_PROFILES_FILE
  to this file; each topic's ROS QoS, biobiped_ros/qos.py, still applies on top of it).

  heartbeatPeriod, estimate: 10 ms (ten control periods). Basis: a reliable writer learns what its
  readers hold only from their acknowledgements, which they send in answer to its heartbeats, and
  a reader repairs a lost sample only after a heartbeat tells it what it missed; Fast DDS's default
  period is 3 s. A node that exits waits for its readers' acknowledgements (ros_params.flush_publishers,
  so a recorder keeps the last periods): with the default the sim's /diagnostics writer waited
  1.6 s for them at every stop, with 10 ms the whole flush took 14 ms (docs/faults.md). The cost:
  one heartbeat submessage (~30 bytes) per writer and matched reader every 10 ms.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="biobiped_default_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>10000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
