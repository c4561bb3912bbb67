# Qualisys QTM real-time (RT) protocol: the bridge's qualisys source (through qtm-rt) and the
# QTM server simulator. Units SI except where QTM's own are named; QTM streams Z-up millimetres
# by default; the client always hands out REP-103 Z-up metres.
/**:
  ros__parameters:
    client:
      host: 127.0.0.1                 # computer running QTM (or skate-ros qtm-server)
      port: 22223                     # QTM's little-endian RT port
      protocol_version: '1.25'        # RT protocol version asked for (qtm-rt 3.1.0's newest)
      up_axis: z                      # axes of the stream: z (QTM default) or y
      length_unit: mm                 # QTM streams millimetres
      force_device_name: FN           # analog device whose channel carries F_N, N
      force_channel: 0
      connect_timeout_s: 5.0          # wait for QTM's answers at most this long, s
      max_queued_frames: 1000         # frames kept for the bridge between polls (8 s at 120 Hz)
    server:
      host: 127.0.0.1                 # bind address (0.0.0.0 = every interface)
      port: 22223                     # 0 = ephemeral (tests)
      rate_hz: 120.0                  # frames per second served
      up_axis: z                      # axes of the stream: z (QTM default) or y
      length_unit: mm                 # m or mm
      residual_mm: 0.5                # residual reported for every visible marker, mm
      force_device_name: FN           # analog device carrying F_N (one channel), N
      force_device_id: 1
      analog_samples_per_frame: 1     # analog samples per mocap frame
      qtm_version: 2024.2 (skate_ros simulator)
