<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS default profile of the rollnoise nodes (installed by rollnoise_ros.rosenv
  as FASTRTPS_DEFAULT_PROFILES_FILE unless you set that variable yourself).

  Only one change to the Fast DDS defaults: reliable writers send their periodic
  heartbeat every 1 ms instead of every 3 s while they hold unacknowledged samples
  (an idle writer sends none). Readers acknowledge on a heartbeat, so
  Publisher.wait_for_all_acked() returns within milliseconds. The simulator's
  flow control (pacing=max) and the end-of-stream handshake of simulator and replay
  rely on it. QoS policies still come from ROS (RMW_FASTRTPS_USE_QOS_FROM_XML unset).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="rollnoise_default_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>1000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
