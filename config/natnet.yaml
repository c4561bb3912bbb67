# NatNet (OptiTrack Motive) streaming: the simulator server, the receiving client and the
# faults the simulator can inject. Units SI; the stream's own axes/units are declared per side
# (Motive streams Y-up by default); the client always hands out REP-103 Z-up metres.
/**:
  ros__parameters:
    server:
      app_name: skate_ros NatNet simulator
      app_version: [3, 2, 0, 0]       # reported in SERVERINFO as the host app's version
      natnet_major: 4                 # stream layout when a client asks for none (or for one
      natnet_minor: 2                 # not served): 3.0, 3.1, 4.0, 4.1 or 4.2
      clock_frequency_hz: 10000000    # host tick rate for the camera stamps (10 MHz, Windows QPC)
      host: 127.0.0.1                 # bind address of both sockets (loopback by default;
                                      # 0.0.0.0 = every interface)
      command_port: 1510              # 0 = ephemeral (tests)
      data_port: 1511                 # 0 = ephemeral (tests)
      multicast: false                # also send every frame to multicast_address:data_port
      multicast_address: 239.255.42.99
      multicast_interface: 127.0.0.1  # interface the multicast frames leave by
      rate_hz: 120.0                  # frames per second served
      up_axis: y                      # axes of the stream: y (Motive default) or z
      length_unit: m                  # m or mm
      marker_set: skateboard          # marker-set name carrying the labelled markers
      model_id: 1                     # high 16 bits of the labeled-marker ids
      marker_size_m: 0.014            # reported size of each labeled marker
      force_device_name: FN           # device that carries the F_N channel (channel 0), N
      force_device_id: 1
      analog_samples_per_frame: 1     # analog samples per channel per mocap frame (devices and
                                      # the force plate; a 1 kHz plate at 125 Hz sends 8)
      rigid_body_name: board          # the board served as a rigid body (visible markers'
      rigid_body_id: 1                # centroid, identity orientation)
      skeleton_name: rider            # a skeleton whose one bone is that rigid body
      skeleton_id: 2
      asset_name: board_asset         # (4.1+) an asset holding the rigid body and the markers
      asset_id: 3
      force_plate_id: 1               # a force plate (Fx Fy Fz Mx My Mz channels, all 0 N/Nm)
      force_plate_serial: SIM-PLATE-1
      camera_name: sim-camera-1       # one camera description at the origin
      latency_s: 0.004                # camera mid-exposure -> data received, s
      transmit_delay_s: 0.0005        # data received -> transmit, s
      clock_epoch_s: 100.0            # host clock at the session's t = 0, s
      start_trigger: modeldef         # start streaming: immediate | connect | modeldef
      client_timeout_s: 10.0          # a unicast client without keep-alive is dropped after this
    client:
      marker_set: skateboard          # marker set whose markers are the labels
      up_axis: y                      # axes of the incoming stream: y or z
      length_unit: m                  # units of the incoming stream: m or mm
      model_id: 1                     # labeled-marker model id whose occluded flags apply
      zero_is_occluded: true          # Motive sends occluded marker-set markers as (0, 0, 0)
      force_device_name: FN           # device whose channel carries F_N, N
      force_channel: 0
      keepalive_interval_s: 1.0       # unicast keep-alive period
      modeldef_retry_s: 0.5           # re-ask for MODELDEF this often while it is missing
      connect_timeout_s: 2.0          # wait for SERVERINFO and MODELDEF at most this long
      receive_buffer_bytes: 4194304   # SO_RCVBUF asked for (the kernel may cap it)
      natnet_major: 4                 # bitstream version the CONNECT request asks for; the
      natnet_minor: 2                 # server's SERVERINFO answer decides what is decoded
      local_host: ''                  # address to bind the client's sockets to; '' = every
                                      # interface (unicast works against any server)
      multicast: false                # receive frames from multicast_address:data_port
      multicast_address: 239.255.42.99
      multicast_interface: ''         # interface address to join the group on; '' = local_host,
                                      # or the kernel's route to the group if that is '' too
      data_port: 1511                 # multicast data port
    faults:
      seed: 0                         # random faults are drawn from this seed
      drop_probability: 0.0           # chance that a frame is not sent
      skip_frames: []                 # frame numbers never sent
      occlusion_probability: 0.0      # chance that a marker is occluded in a frame
      truncate_frames: []             # frame numbers sent cut short (header fixed up)
      bad_count_frames: []            # frame numbers sent with a marker-set count of 2^31-1
      garbage_frames: []              # frame numbers replaced by random bytes
