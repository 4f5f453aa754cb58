rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 18659629563
  files:
  - duration:
      nanoseconds: 18659629563
    message_count: 21011
    path: upshift_series.mcap
    starting_time:
      nanoseconds_since_epoch: 1797402685214506202
  message_count: 21011
  relative_file_paths:
  - upshift_series.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1797402685214506202
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 10421
    topic_metadata:
      name: /bench/torque_reference
      offered_qos_profiles: []
      serialization_format: cdr
      type: mrfdct_interfaces/msg/TorqueReference
      type_description_hash: 
        RIHS01_268eaeb7f136c565410793bf80e0065907cbbb640e813959d307b32fc1a0cbe5
  - message_count: 10421
    topic_metadata:
      name: /bench/measurement
      offered_qos_profiles: []
      serialization_format: cdr
      type: mrfdct_interfaces/msg/BenchMeasurement
      type_description_hash: 
        RIHS01_fb278b94482fe975bfca168b9fa58cac489158e1994bacdac8ff050a9d276822
  - message_count: 169
    topic_metadata:
      name: /bench/gear_state
      offered_qos_profiles: []
      serialization_format: cdr
      type: mrfdct_interfaces/msg/GearState
      type_description_hash: 
        RIHS01_5185066492bb9fa3a28e0f8d347b917d9564e91a93043656ff4701dbf857338d
  version: 9
