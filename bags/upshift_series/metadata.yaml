rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 20170800711
  files:
  - duration:
      nanoseconds: 20170800711
    message_count: 21330
    path: upshift_series.mcap
    starting_time:
      nanoseconds_since_epoch: 1797098475615583009
  message_count: 21330
  relative_file_paths:
  - upshift_series.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1797098475615583009
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 10581
    topic_metadata:
      name: /bench/measurement
      offered_qos_profiles: []
      serialization_format: cdr
      type: mrfdct_interfaces/msg/BenchMeasurement
      type_description_hash: 
        RIHS01_fb278b94482fe975bfca168b9fa58cac489158e1994bacdac8ff050a9d276822
  - message_count: 10580
    topic_metadata:
      name: /bench/torque_reference
      offered_qos_profiles: []
      serialization_format: cdr
      type: mrfdct_interfaces/msg/TorqueReference
      type_description_hash: 
        RIHS01_268eaeb7f136c565410793bf80e0065907cbbb640e813959d307b32fc1a0cbe5
  - message_count: 169
    topic_metadata:
      name: /bench/gear_state
      offered_qos_profiles: []
      serialization_format: cdr
      type: mrfdct_interfaces/msg/GearState
      type_description_hash: 
        RIHS01_5e80ddb3b1fce4ff090f2e18388aad9e9e529142ef21a6e1b8ea02c44d5a80fb
  version: 9
