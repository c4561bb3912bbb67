# Recorder node: every topic of the graph into a rosbag2-compatible MCAP bag.
recorder:
  ros__parameters:
    output_dir: bags           # bags are written to <output_dir>/<bag_name>/
    bag_name: ''               # empty: skate_<UTC date-time>
    record_all: true           # also record any other topic that appears
    discovery_period_s: 0.5    # how often new topics are looked for
    queue_depth: 1000          # subscription depth (the recorder must not lose messages)
    # Every period the open chunk is closed and metadata.yaml rewritten with the counts on
    # disk: a crash loses at most this much, and the bag still says what it holds.
    metadata_period_s: 2.0
    diagnostics_period_s: 1.0  # /diagnostics: recording / recording stopped (write error)
    # Nothing but /diagnostics written for this long (or yet): /diagnostics says so (WARN)
    stale_after_s: 1.0
