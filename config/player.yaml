# Player node: republishes a bag (the serialized bytes as recorded) with /clock.
player:
  ros__parameters:
    bag: ''                    # bag directory or .mcap file
    rate: 1.0                  # 1 = real time, 2 = twice as fast, 0 = as fast as possible
    only_topics: []            # empty: every topic of the bag
    publish_clock: true        # rosgraph_msgs/Clock from the bag's time (for use_sim_time)
    # /clock before a message whose log time is at least this past the last /clock: 1 ms gives
    # every frame time of a mocap bag (<= 1 kHz) its own /clock, so a recorder on sim time logs
    # each frame at its original time
    clock_period_s: 0.001
    # Wait up to this long until a subscriber is matched and so is every subscription the
    # graph knows of on each topic (a loaded machine can take seconds to discover), then
    # this long for late ones.
    wait_for_subscribers_s: 10.0
    discovery_settle_s: 0.3
    queue_depth: 1000
