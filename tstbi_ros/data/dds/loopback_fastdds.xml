<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile of every tstbi process (unless the environment names another, or the
     launch asks for SUBNET): no socket on any address but the loopback.
     - Participants use only shared memory and UDPv4 restricted to 127.0.0.1 (an interface
       whitelist applies to the listening sockets of discovery and user data alike), instead
       of the builtin transports, which bind 0.0.0.0 and every interface.
     - Reliable writers send heartbeats every 10 ms instead of the default 3 s, so a wait for
       acknowledgements ends as soon as the readers have the samples (the player in fast mode
       between batches, the ground motion, and every publishing node as it exits: its last
       samples reach the recorder before it goes).
     rmw_fastrtps applies the ROS QoS (history, depth, reliability, durability) on top. -->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>tstbi_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>tstbi_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="tstbi_loopback_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>tstbi_shm</transport_id>
          <transport_id>tstbi_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
    <data_writer profile_name="tstbi_quick_acks_writer" is_default_profile="true">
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
