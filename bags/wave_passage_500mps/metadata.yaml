rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 3980000000
  starting_time:
    nanoseconds_since_epoch: 1767225600010000000
  message_count: 880
  topics_with_message_count:
  - topic_metadata:
      name: /train_response
      type: tstbi_msgs/msg/TrainResponse
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 100000
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: system_default
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_20034b7e189502dcca755273d3828a7341469b15e72541d83ac92c5f7b41b9f1
    message_count: 399
  - topic_metadata:
      name: /safety_indices
      type: tstbi_msgs/msg/SafetyIndices
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 100000
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: system_default
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_8b009eae1a6ba926f9c47d2402fd9c50a19eb373561d5b6b6bdd9067787af6ef
    message_count: 399
  - topic_metadata:
      name: /speed_advisory
      type: tstbi_msgs/msg/SpeedAdvisory
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1000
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
      type_description_hash: RIHS01_aa97a3e1808d0d1c861f4a22415ff2a4e163630519da0cde84143c6548fbaac4
    message_count: 2
  - topic_metadata:
      name: /train_state
      type: tstbi_msgs/msg/TrainState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 100000
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: system_default
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_08765b9121a3c420adc15946b3c7fd48ec6688f12f5b4b7b7f5771ec095e4535
    message_count: 80
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - wave_passage_500mps_0.mcap
  files:
  - path: wave_passage_500mps_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1767225600010000000
    duration:
      nanoseconds: 3980000000
    message_count: 880
  custom_data:
    tstbi.run: '{"inputs": {"at_rest": false, "duration_s": 4.0, "scenario_toml":
      "[stream]\nsample_rate_hz = 200.0\nblock_samples = 10\nlead_in_s = 0.0\nline_azimuth_deg
      = 0.0\n[source]\nkind = \"record\"\nlength = \"shortest\"\nbaseline = \"mean\"\nrecord
      = \"elcentro1940\"\nscale_pga_g = 0.2\n[spatial]\nkind = \"wave_passage\"\napparent_velocity_mps
      = 500.0\nangle_deg = 0.0\n[[station]]\nid = \"GM00\"\nchainage_m = 0.0\n[[station]]\nid
      = \"GM08\"\nchainage_m = 256.0\n[[station]]\nid = \"GM15\"\nchainage_m = 480.0\n",
      "silent": {}}, "layout": "[layout]\nsample_rate_hz = 200.0\nwave_delays_s =
      [0.0, 0.512, 0.96]\n[[station]]\nid = \"GM00\"\nchainage_m = 0.0\n[[station]]\nid
      = \"GM08\"\nchainage_m = 256.0\n[[station]]\nid = \"GM15\"\nchainage_m = 480.0\n",
      "made_by": "tstbi bags make wave_passage_500mps", "parameters": {"safety": {"cars":
      ["motor", "trailer"], "start_m": -5.0}, "simulator": {"cars": ["motor", "trailer"],
      "publish_rate_hz": 100.0, "speed_kmh": 300.0, "start_m": -5.0}, "train": {"speed_kmh":
      300.0, "start_m": -5.0}}, "shows": "multi-support input: El Centro 0.2 g passing
      at 500 m/s (0.96 s from the first pier to the last)", "version": 1}'
  ros_distro: jazzy
