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
      # Every session read (any format) is checked against these before anyone uses it.
      max_rate_hz: 20000.0            # fast motion-capture cameras reach ~10 kHz
      max_duration_s: 864000.0        # 10 days: beyond that the times are not a capture's
      # the median frame step times the rate must lie in [1/x, x]: more than 3 of 4 frames
      # dropped, or times in the wrong unit, is not a capture at that rate
      step_rate_ratio_max: 4.0
      max_abs_position_m: 10000.0     # a coordinate beyond 10 km is not a capture volume's
      max_abs_force_n: 100000.0       # a rider's lateral force is ~100 N (Ito Table 1: <= 106 N)
      # The widest distance between two markers (median over frames): docs/MODEL.md's board
      # puts the front and rear markers 2 d = 0.6 m apart (l = 0.8 m). A factor 10 either
      # way is a unit mistake (mm as cm, cm as m, ...), so the bounds sit inside it.
      board_extent_m: [0.1, 3.0]
    c3d:
      analog_ratio: 1                 # analog samples per point frame when writing
      # Reading: ezc3d runs in a child process, killed past this time or address space (a
      # malformed file can make it loop or allocate without bound). A 10 min, 50-marker capture
      # at 120 Hz (57 MB) reads in about 2 s.
      read_timeout_s: 60.0
      reader_memory_mb: 4096
      # POINT:RATE above this is not a motion-capture rate (fast camera systems reach ~10 kHz)
      max_rate_hz: 20000.0
      # bound on the frames a file may declare: 24 h at 1 kHz
      max_frames: 86400000
    csv:
      float_digits: 17                # significant digits (17 round-trips a float64 exactly)
