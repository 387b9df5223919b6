rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 3999233420
  starting_time:
    nanoseconds_since_epoch: 1798074399462992064
  message_count: 501
  topics_with_message_count:
  - topic_metadata:
      name: /rollnoise/scenario
      type: rollnoise_interfaces/msg/Scenario
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_14f275e5f8fbb32d8d2504353cc60469170a6f695b3285974091c1049c9c5af0
    message_count: 1
  - topic_metadata:
      name: /rollnoise/wheelset_0/axlebox_acceleration
      type: rollnoise_interfaces/msg/VibrationChunk
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_b64f5388c4dea4401051c9dbf4c44864b2b407b6f1866d84d56b88589b49f499
    message_count: 100
  - topic_metadata:
      name: /rollnoise/wheelset_0/contact_force
      type: rollnoise_interfaces/msg/VibrationChunk
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_b64f5388c4dea4401051c9dbf4c44864b2b407b6f1866d84d56b88589b49f499
    message_count: 100
  - topic_metadata:
      name: /rollnoise/wheelset_0/rail_acceleration
      type: rollnoise_interfaces/msg/VibrationChunk
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_b64f5388c4dea4401051c9dbf4c44864b2b407b6f1866d84d56b88589b49f499
    message_count: 100
  - topic_metadata:
      name: /rollnoise/wheelset_0/wheel_acceleration
      type: rollnoise_interfaces/msg/VibrationChunk
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_b64f5388c4dea4401051c9dbf4c44864b2b407b6f1866d84d56b88589b49f499
    message_count: 100
  - topic_metadata:
      name: /tf
      type: tf2_msgs/msg/TFMessage
      serialization_format: cdr
      offered_qos_profiles:
      - history: unknown
        depth: 0
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087
    message_count: 100
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - sample_0.mcap
  files:
  - path: sample_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1798074399462992064
    duration:
      nanoseconds: 3999233420
    message_count: 501
  custom_data:
    recorder: rollnoise_ros.nodes.record
    log_time: receive time (system clock, ns); publish_time = source timestamp
  ros_distro: jazzy
