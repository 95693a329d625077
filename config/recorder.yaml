# Parameters of cpg_bringup's recorder_node (docs/recording.md).
#   install/cpg_bringup/lib/cpg_bringup/recorder_node --ros-args \
#       --params-file config/recorder.yaml -p output:=runs/<run>/recording
recorder:
  ros__parameters:
    # Bag directory to create: <output>/<basename>_0.mcap + metadata.yaml + counts.json.
    # Empty: rosbag2_<date-time> in the working directory. Usually given with -p output:=...
    output: ''
    # Which topics: an explicit list (empty list: all), a regex they must match, a regex
    # of topics to leave out. Topics that appear later are picked up (discovery poll).
    topics: []
    # Subscribed at start, before any publisher exists: topic=pkg/msg/Type[@qos] with qos
    # reliable (default), best_effort or transient_local.
    preset_topics: []
    topic_pattern: ''
    exclude_pattern: ''
    include_hidden_topics: false
    discovery_period_s: 0.2
    # Keep-last depth of each recording subscription (a burst waits here to be written).
    queue_depth: 1000
    # MCAP chunks: zstd-compressed, closed at chunk_size uncompressed bytes or when
    # chunk_interval_s old. A SIGKILL loses at most the chunk in progress.
    compression: zstd
    chunk_size: 1048576
    chunk_interval_s: 1.0
    # Splitting (0: never): by file size [bytes] and by span of receive time [s].
    max_bag_size: 0
    max_bag_duration_s: 0.0
    # metadata.yaml and counts.json are refreshed while recording, every status_period_s.
    status_period_s: 2.0
    # On SIGINT/SIGTERM: keep taking queued messages until quiet (0.3 s) or this long.
    drain_timeout_s: 2.0
