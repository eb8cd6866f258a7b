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

  leaseAnnouncement, estimate: 250 ms (Fast DDS's default: 3 s). Basis: a participant that joins
  after the others (the study's second planning node, started once the plan is written, seconds
  after that run's controller) is found when an earlier participant next announces itself: the plan
  reached the waiting controller 1.4 and 2.5 s after it was published in two runs with the default
  (docs/faults.md); a quarter of a second is short against a node's ~2 s start and long against the
  handling of one announcement. The cost: one participant announcement (a few hundred bytes) per
  process every 250 ms to each localhost peer. Discovery stays on loopback
  (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; eth0's transmit counter did not move over a study).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="biobiped_default_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="biobiped_default_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>10000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
