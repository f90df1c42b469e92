<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile for a deployment beyond the loopback (discovery range SUBNET or
     SYSTEM_DEFAULT; with LOCALHOST, loopback_fastdds.xml holds this and the loopback-only
     transports). Reliable writers send
     heartbeats every 10 ms instead of the default 3 s, so a wait ends as soon as the readers
     have the samples (the player in fast mode between batches, the ground motion, and every
     publishing node as it exits: its last samples reach the recorder before it goes).
     rmw_fastrtps applies the ROS QoS (history, depth, reliability, durability) on top of this
     default profile. -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <data_writer profile_name="tstbi_player_writer" is_default_profile="true">
      <qos>
        <reliability>
          <kind>RELIABLE</kind>
        </reliability>
      </qos>
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>10000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
