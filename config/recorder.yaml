# Recorder node: every topic of the graph into a rosbag2-compatible MCAP bag.
recorder:
  ros__parameters:
    output_dir: bags           # bags are written to <output_dir>/<bag_name>/
    bag_name: ''               # empty: skate_<UTC date-time>
    record_all: true           # also record any other topic that appears
    discovery_period_s: 0.5    # how often new topics are looked for
    queue_depth: 1000          # subscription depth (the recorder must not lose messages)
