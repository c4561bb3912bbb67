# Wearable link node: the rider warning forwarded to a device that does not run ROS, as the
# 14-byte frame of docs/WEARABLE.md, over a serial port or UDP.
wearable_link:
  ros__parameters:
    transport: serial               # serial (USB CDC) or udp (WiFi)
    serial:
      port: /dev/ttyACM0            # the device's port (a /dev/serial/by-id/ name survives replugging)
      baud: 115200                  # a USB CDC port ignores it; a UART needs the device's rate
    udp:
      host: 192.168.4.1             # the device, or a broadcast address with broadcast: true
      port: 5790
      broadcast: false
      interface: ''                 # send from this interface (name or IPv4 address); '' = as routed
    heartbeat_hz: 20.0              # a frame at least this often (the warning's own rate)
    upstream_timeout_s: 0.25        # no warning this long: frames say STALE ("no warning"),
                                    #   under the device's 0.5 s silence timeout
    check_period_s: 0.01            # how often the heartbeat and the reopen are checked
    reopen_min_s: 0.1               # a lost port is reopened after this, doubling ...
    reopen_max_s: 2.0               # ... up to this
    diagnostics_period_s: 1.0
    queue_depth: 100                # warnings held while a callback runs (as the monitor's)
