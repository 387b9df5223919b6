rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 3999922109
  starting_time:
    nanoseconds_since_epoch: 1797278497001094810
  message_count: 301
  topics_with_message_count:
  - topic_metadata:
      name: /rollnoise/contact_force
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
      type_description_hash: RIHS01_a590248efcd73103f8612e98323cca4f7e5f6c5cf916db56cbec1d1202e0128d
    message_count: 100
  - topic_metadata:
      name: /rollnoise/rail_accel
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
      type_description_hash: RIHS01_a590248efcd73103f8612e98323cca4f7e5f6c5cf916db56cbec1d1202e0128d
    message_count: 100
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
      type_description_hash: RIHS01_b5cd95db94356f759516bdb0d653c4412360e306a8be126176512c34cd259d51
    message_count: 1
  - topic_metadata:
      name: /rollnoise/wheel_accel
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
      type_description_hash: RIHS01_a590248efcd73103f8612e98323cca4f7e5f6c5cf916db56cbec1d1202e0128d
    message_count: 100
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - sample_0.mcap
  files:
  - path: sample_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1797278497001094810
    duration:
      nanoseconds: 3999922109
    message_count: 301
  custom_data:
    recorder: rollnoise_ros.record
    log_time: receive time (system clock, ns); publish_time = source timestamp
  ros_distro: jazzy
