rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 4455700368
  files:
  - duration:
      nanoseconds: 4455700368
    message_count: 5042
    path: gear2_sine_1p5hz.mcap
    starting_time:
      nanoseconds_since_epoch: 1797402667854856379
  message_count: 5042
  relative_file_paths:
  - gear2_sine_1p5hz.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1797402667854856379
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 2521
    topic_metadata:
      name: /bench/measurement
      offered_qos_profiles: []
      serialization_format: cdr
      type: mrfdct_interfaces/msg/BenchMeasurement
      type_description_hash: 
        RIHS01_fb278b94482fe975bfca168b9fa58cac489158e1994bacdac8ff050a9d276822
  - message_count: 2521
    topic_metadata:
      name: /bench/current_command
      offered_qos_profiles: []
      serialization_format: cdr
      type: mrfdct_interfaces/msg/ClutchCurrents
      type_description_hash: 
        RIHS01_c8ba0e2570ae9c6fd840dd0cf1b0e53229b56eb61a134c22626845e6e6d7e09e
  version: 9
