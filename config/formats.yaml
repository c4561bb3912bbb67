# File formats: rosbag2-compatible MCAP writer and the session readers/writers
# (skate_ros/formats, documented in docs/FORMATS.md).
/**:
  ros__parameters:
    mcap:
      # A chunk is closed when it holds this many uncompressed bytes or spans this much log time,
      # whichever comes first: a crash or SIGINT loses at most the chunk being filled. 1 s at
      # 120 Hz x 12 topics x ~250 B is ~360 kB.
      chunk_size_bytes: 393216
      chunk_max_span_s: 1.0
      compression: zstd               # zstd | lz4 | none
      # rosbag2 metadata.yaml: rewritten at close; also rewritten when a topic is added
      ros_distro: kilted
    session:
      # Header stamps of a written session = this epoch + t (unless the session's meta holds
      # start_epoch_ns). 2024-01-01T00:00:00Z.
      start_epoch_ns: 1704067200000000000
      # Matching a force sample to a marker frame by stamp: at most this fraction of a period.
      force_match_periods: 0.5
    c3d:
      analog_ratio: 1                 # analog samples per point frame when writing
    csv:
      float_digits: 17                # significant digits (17 round-trips a float64 exactly)
