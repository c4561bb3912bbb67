# Mutations of the NatNet and Qualisys rules: each must make its test fail.
- file: skate_ros/natnet/transport.py
  find: "            ok = sender in self._allowed"
  replace: "            ok = True"
  why: datagrams from another sender than the server must be discarded and counted
  test: test/natnet/test_server.py::test_only_the_server_is_heard_a_forged_serverinfo_and_injected_frames_are_counted
- file: skate_ros/natnet/transport.py
  find: "        bind_host = local_host or ANY_INTERFACE"
  replace: "        bind_host = local_host or '127.0.0.1'"
  why: the default local_host binds every interface, so a server on another address is reached
  test: test/natnet/test_netns.py::test_unicast_to_a_server_on_another_address[]
- file: skate_ros/natnet/decoder.py
  find: "                  and not data[end:].strip(b'\\0'))"
  replace: "                  and False)"
  why: the SDK Python sample sends requests as n_bytes 0 followed by one NUL byte
  test: test/natnet/test_codec.py::test_requests_in_every_form_the_sdk_clients_send
- file: skate_ros/natnet/packets.py
  find: "RB_DESC_ORIENTATION_SINCE: Version = (4, 2)"
  replace: "RB_DESC_ORIENTATION_SINCE: Version = (4, 1)"
  why: the rigid-body description quaternion exists from 4.2 only (SDK 4.3 NatNetClient.py)
  test: test/natnet/test_codec.py::test_42_rigid_body_description_is_16_bytes_longer_by_its_quaternion
- file: skate_ros/natnet/wire.py
  find: "PLATE_GEOMETRY = struct.Struct('<2f3f144f12f')"
  replace: "PLATE_GEOMETRY = struct.Struct('<2f3f144f9f')"
  why: a force-plate description has four corners (PacketClient.cpp 4.0, NatNetClient.py 4.3)
  test: test/natnet/test_pypi_natnet.py::test_pypi_natnet_reads_three_force_plate_corners
- file: skate_ros/natnet/client.py
  find: "            if not math.isfinite(stamp):"
  replace: "            if False:"
  why: a frame without ticks and with a NaN timestamp is a counted per-frame error
  test: test/natnet/test_client.py::test_no_ticks_and_a_nan_timestamp_is_a_counted_per_frame_error
- file: skate_ros/natnet/client.py
  find: "            if not version_supported(record.version):"
  replace: "            if False:"
  why: an unsupported server version is reported with its number and what to set in Motive
  test: test/natnet/test_client.py::test_unsupported_server_version_says_which_and_what_to_set_in_motive
- file: skate_ros/natnet/server.py
  find: "            return (int(asked[0]), int(asked[1]))"
  replace: "            return self.version"
  why: the simulator answers a unicast CONNECT in the version it asks for
  test: test/natnet/test_server.py::test_each_client_gets_the_version_it_asks_for_with_every_section
- file: skate_ros/qualisys/client.py
  find: "    return MarkerFrame(int(packet.framenumber), packet.timestamp * 1e-6, mapping.labels,"
  replace: "    return MarkerFrame(int(packet.framenumber), packet.timestamp * 1e-3, mapping.labels,"
  why: QTM timestamps are microseconds
  test: test/qualisys/test_qtm.py::test_qualisys_source_hands_out_z_up_metres_nan_occlusion_and_force
- file: skate_ros/qualisys/client.py
  find: "    raw = raw[mapping.index]"
  replace: "    raw = raw[:len(mapping.index)]"
  why: the source hands out the labels the bridge asks for, in its order, not QTM's
  test: test/qualisys/test_qtm.py::test_qualisys_source_hands_out_z_up_metres_nan_occlusion_and_force
