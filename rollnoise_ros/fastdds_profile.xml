<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS default profile of the rollnoise nodes (installed by rollnoise_ros.rosenv
  as FASTRTPS_DEFAULT_PROFILES_FILE unless you set that variable yourself).

  Two changes to the Fast DDS defaults; QoS policies still come from ROS
  (RMW_FASTRTPS_USE_QOS_FROM_XML unset), discovery from ROS_AUTOMATIC_DISCOVERY_RANGE.

  1. Reliable writers send their periodic heartbeat every 1 ms instead of every 3 s
     while they hold unacknowledged samples (an idle writer sends none). Readers
     acknowledge on a heartbeat, so Publisher.wait_for_all_acked() returns within
     milliseconds. The simulator's flow control (pacing=max) and the end-of-stream
     handshake of simulator and replay rely on it.

  2. The shared-memory transport gets a port queue of 16384 messages (default 512) and
     a 32 MiB segment (default 512 KiB). A consumer stopped for a few seconds (SIGSTOP,
     a debugger, a loaded host) fills a 512-message port within about 1.5 s at rollnoise's
     rates; the sender then checks the port's health, finds no listener within its 1 s
     timeout and never delivers to it again: the consumer is cut off for good and sees no
     gap. With the larger port and segment the backlog waits instead, for stops of some
     10 s of a wheelset's stream (docs/ROS.md, "Queues and memory limits": 23 of 24 backlog
     runs resumed, against 9 of 12 with the defaults). The segment is shared memory that is
     touched only as it fills. The
     UDPv4 transport is the builtin one, unchanged (every interface, as Fast DDS's
     default; discovery stays local with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>rollnoise_shm</transport_id>
      <type>SHM</type>
      <segment_size>33554432</segment_size>
      <port_queue_capacity>16384</port_queue_capacity>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>rollnoise_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="rollnoise_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>rollnoise_shm</transport_id>
        <transport_id>rollnoise_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
  <data_writer profile_name="rollnoise_default_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>1000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
