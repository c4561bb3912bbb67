# The main job (`./skate demo`): the simulated rider served over NatNet on loopback, through the
# bridge, estimator and wobble monitor, every topic recorded to an MCAP bag under bags/.
demo:
  ros__parameters:
    trial: 5                  # Table 1 row the simulated rider performs
    duration_s: 10.0          # session length, s
    rider_config: rider.yaml  # noise, marker heights, occlusions... of the simulated rider
    natnet_version: '4.2'     # 3.0-4.2 (the bridge asks for 4.2; each client is served its own)
    stream_up_axis: y         # serve Y-up like Motive's default, so the bridge converts
    stream_length_unit: mm    # and in millimetres, so the unit conversion is exercised too
    # A rider leaning on vision more than on the feet (Rosatello's W_s): Model 2 then has a
    # wobble speed (about 6.1 m/s) inside the 0-6.3 m/s that trial 5 reaches in 10 s, so the
    # warning path runs. Rosatello's Table 1 rider (W_s = 0.5) never wobbles below 20 m/s.
    somatosensory_weight: 0.05
    output_dir: bags
    layout: processes         # processes (one per node, as deployed) | one-process
    discovery_timeout_s: 60.0 # wait at most this long for the nodes to find each other (14-16 s
                              #   seen on a loaded machine); the session starts after it
    timeout_margin_s: 30.0    # give up this long after the session should have ended
    drain_timeout_s: 5.0      # after the last frame, wait while estimates still come out
