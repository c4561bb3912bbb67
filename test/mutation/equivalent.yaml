# Surviving mutants examined and found equivalent (no input tells them from the code), per
# module of test/mutation/run_mutmut.py, by their change as docs/mutations/mutmut.md shows it.
frame_gate:
  ? '- pos[bad_rows] = np.nan  # an inf or half-NaN row is no measurement / + pos[bad_rows] = None  # an inf or half-NaN row is no measurement'
  : positions are a float64 array, where numpy stores None as NaN
  '- if -self.restart_after_frames < step < 0: / + if -self.restart_after_frames < step <= 0:': a step of 0 has already returned DROP (a duplicate) two lines above
  '- if -self.restart_after_frames < step < 0: / + if -self.restart_after_frames < step < 1:': frame numbers are integers, and a step of 0 has already returned DROP
  '- if step < 0 or frame.stamp_s < last.stamp_s: / + if step <= 0 or frame.stamp_s < last.stamp_s:': a step of 0 has already returned DROP (a duplicate)
  '- if step < 0 or frame.stamp_s < last.stamp_s: / + if step < 1 or frame.stamp_s < last.stamp_s:': frame numbers are integers, and a step of 0 has already returned DROP
  '- elif step > 1: / + elif step >= 1:': a step of 1 adds step - 1 = 0 dropped frames
wobble_table:
  '- return list(rows[min(j, len(speeds) - 1)]) / + return list(rows[min(j, len(speeds) + 1)])': 'j is bisect_right(...) - 1, never above len(speeds) - 1: both minima are j'
warning:
  '- self._clear_since: float | None = None / + self._clear_since: float | None = ""': 'never read before it is set: the first frame either raises (setting None) or keeps OK (raw >= OK always)'
  '- self._stale_published: float | None = None / + self._stale_published: float | None = ""': read only when the level is already STALE, which check_stale reaches only by setting it
  ? '- a = Assessment(stamp_s, OK, CLEAR, ''ok'', speed, accel, m.model2_critical_speed_mps, / + a = Assessment(stamp_s, None, CLEAR, ''ok'', speed, accel, m.model2_critical_speed_mps,'
  : 'overwritten before use: a.level, a.state and a.message are set from the policy below'
  ? '- a = Assessment(stamp_s, OK, CLEAR, ''ok'', speed, accel, m.model2_critical_speed_mps, / + a = Assessment(stamp_s, OK, None, ''ok'', speed, accel, m.model2_critical_speed_mps,'
  : 'overwritten before use: a.level, a.state and a.message are set from the policy below'
  ? '- a = Assessment(stamp_s, OK, CLEAR, ''ok'', speed, accel, m.model2_critical_speed_mps, / + a = Assessment(stamp_s, OK, CLEAR, None, speed, accel, m.model2_critical_speed_mps,'
  : 'overwritten before use: a.level, a.state and a.message are set from the policy below'
  ? '- a = Assessment(stamp_s, OK, CLEAR, ''ok'', speed, accel, m.model2_critical_speed_mps, / + a = Assessment(stamp_s, OK, CLEAR, ''XXokXX'', speed, accel, m.model2_critical_speed_mps,'
  : 'overwritten before use: a.level, a.state and a.message are set from the policy below'
  ? '- a = Assessment(stamp_s, OK, CLEAR, ''ok'', speed, accel, m.model2_critical_speed_mps, / + a = Assessment(stamp_s, OK, CLEAR, ''OK'', speed, accel, m.model2_critical_speed_mps,'
  : 'overwritten before use: a.level, a.state and a.message are set from the policy below'
csv_session:
  '- text = path.read_text(encoding=''utf-8'') / + text = path.read_text(encoding=None)': None is the locale's encoding, UTF-8 on every machine the project runs on (Python's C-locale coercion included); a Latin-1 locale would tell them apart
  '- text = path.read_text(encoding=''utf-8'') / + text = path.read_text(encoding=''UTF-8'')': 'codec names are case-insensitive: the same codec'
  '- markers[np.isnan(markers).any(axis=2)] = np.nan / + markers[np.isnan(markers).any(axis=2)] = None': markers is a float64 array, where numpy stores None as NaN
  '- force = np.full(n, np.nan) / + force = np.full(n, None)': Session holds force_n as a float64 array, where None becomes NaN
  ? '- row += [cell(float(v) * scale) for v in session.markers[i].reshape(-1)] / + row += [cell(float(v) * scale) for v in session.markers[i].reshape(-2)]'
  : numpy's reshape takes any negative size as the one to infer
  ? '- Path(path).write_text(''\n''.join(lines) + ''\n'', encoding=''utf-8'') / + Path(path).write_text(''\n''.join(lines) + ''\n'', encoding=None)'
  : None is the locale's encoding, UTF-8 on every machine the project runs on (Python's C-locale coercion included); a Latin-1 locale would tell them apart
  '- Path(path).write_text(''\n''.join(lines) + ''\n'', encoding=''utf-8'') / + Path(path).write_text(''\n''.join(lines) + ''\n'', )': None is the locale's encoding, UTF-8 on every machine the project runs on (Python's C-locale coercion included); a Latin-1 locale would tell them apart
  ? '- Path(path).write_text(''\n''.join(lines) + ''\n'', encoding=''utf-8'') / + Path(path).write_text(''\n''.join(lines) + ''\n'', encoding=''UTF-8'')'
  : 'codec names are case-insensitive: the same codec'
marker_cloud:
  ? '- data = bytes(data) if not isinstance(data, np.ndarray) else data.tobytes() / + data = bytes(data) if (not isinstance(data, np.ndarray)) or True else data.tobytes()'
  : bytes() of a numpy array is its buffer in C order, the bytes tobytes() gives
  '- if width <= SMALL_CLOUD: / + if width < SMALL_CLOUD:': a cloud of exactly SMALL_CLOUD points then goes through the numpy path, which gives the same rows, numbers, flags and errors (test_small_clouds_pack_and_unpack_as_the_array_path)
  '- raw = np.frombuffer(data, dtype=np.uint8) / + raw = np.frombuffer(data, dtype=None)': 'raw is only viewed as POINT_DTYPE: a float64 view of the same bytes (a multiple of 32 long) gives the same records'
  '- raw = np.frombuffer(data, dtype=np.uint8) / + raw = np.frombuffer(data, )': 'the same: the default dtype is float64, and raw is only viewed as POINT_DTYPE'
  '- flag_arr = np.zeros(k, dtype=np.int64) / + flag_arr = np.zeros(k, dtype=None)': zeros of float64 written into the uint16 flags field are the same zeros
  '- flag_arr = np.asarray(flags, dtype=np.int64).reshape(-1) / + flag_arr = np.asarray(flags, dtype=np.int64).reshape(-2)': numpy's reshape takes any negative size as the one to infer
  '- if flags is None and k <= SMALL_CLOUD: / + if flags is None and k < SMALL_CLOUD:': a cloud of exactly SMALL_CLOUD markers then goes through the numpy path, which packs the same bytes (test_small_clouds_pack_and_unpack_as_the_array_path)
  '- flag_arr = np.zeros(k, dtype=np.int64) / + flag_arr = np.zeros(k, )': 'the default dtype is float64: its zeros written into the uint16 flags field are the same zeros'
clock:
  '- self._last_source: float | None = None / + self._last_source: float | None = ""': read only once the applied offset is set, by a previous map() that also set it
  '- self.start(-1, float(''nan'')) / + self.start(-2, float(''nan''))': 'any negative first number means no session started: -2 takes the same branch as -1'
  '- self.start(-1, float(''nan'')) / + self.start(-1, float(''NAN''))': float() reads NaN in any case
  ? '- self._ring: deque[tuple[int, float]] = deque(maxlen=4 * self.SPAN) / + self._ring: deque[tuple[int, float]] = deque(maxlen=None)'
  : 'the ring never reaches its maxlen: the loop above it keeps at most SPAN + 1 entries'
  ? '- self._ring: deque[tuple[int, float]] = deque(maxlen=4 * self.SPAN) / + self._ring: deque[tuple[int, float]] = deque(maxlen=5 * self.SPAN)'
  : 'the ring never reaches its maxlen: the loop above it keeps at most SPAN + 1 entries'
  ? '- self._last_t = -math.inf   # the last time returned, and its frame''s stamp - first / + self._last_t = None   # the last time returned, and its frame''s stamp - first'
  : 'never read as set: after start() the period is NaN until MIN_SAMPLES spans, and those first frames are timed by _stamp_time, which sets it'
  ? '- self._last_t = -math.inf   # the last time returned, and its frame''s stamp - first / + self._last_t = +math.inf   # the last time returned, and its frame''s stamp - first'
  : 'never read as set: after start() the period is NaN until MIN_SAMPLES spans, and those first frames are timed by _stamp_time, which sets it'
  '- self._last_since = 0.0 / + self._last_since = None': 'never read as set: the first frames after start() are timed by _stamp_time, which sets it'
  '- self._last_since = 0.0 / + self._last_since = 1.0': 'never read as set: the first frames after start() are timed by _stamp_time, which sets it'
  '- len(self._periods) < 64 or self._seen % self.SPAN == 0): / + len(self._periods) <= 64 or self._seen % self.SPAN == 0):': 'the samples number 64 only once, at the 64th seen (every sample is kept until 512, and a decimation leaves 256), where 64 % SPAN == 0 updates the period anyway'
  '- len(self._periods) < 64 or self._seen % self.SPAN == 0): / + len(self._periods) < 65 or self._seen % self.SPAN == 0):': 'the samples number 64 only once, at the 64th seen (every sample is kept until 512, and a decimation leaves 256), where 64 % SPAN == 0 updates the period anyway'
convert:
  '- self._keys: tuple = () / + self._keys: tuple = None': either differs from the first fill's keys (a tuple), so the pairs are built; for no values at all both leave the status with no pairs
  '- return all(map(math.isfinite, values)) / + return all(None)': the fast path's TypeError falls through to the numpy path below, which gives the same answer (slower)
  '- return all(map(math.isfinite, values)) / + return all(map(None, values))': the fast path's TypeError falls through to the numpy path below, which gives the same answer (slower)
  '- return all(map(math.isfinite, values)) / + return all(map(math.isfinite, None))': the fast path's TypeError falls through to the numpy path below, which gives the same answer (slower)
  '- return all(map(math.isfinite, values)) / + return all(map(values))': the fast path's TypeError falls through to the numpy path below, which gives the same answer (slower)
  '- return all(map(math.isfinite, values)) / + return all(map(math.isfinite, ))': the fast path's TypeError falls through to the numpy path below, which gives the same answer (slower)
  ? '- self._cov = np.diag([0.0, 0.0] + [self.UNOBSERVED_VARIANCE] * 3 + [0.0]) / + self._cov = np.diag([1.0, 0.0] + [self.UNOBSERVED_VARIANCE] * 3 + [0.0])'
  : the observed diagonal entries (0, 1, 5) are overwritten by the EKF's blocks on every fill before the covariance is sent
  ? '- self._cov = np.diag([0.0, 0.0] + [self.UNOBSERVED_VARIANCE] * 3 + [0.0]) / + self._cov = np.diag([0.0, 1.0] + [self.UNOBSERVED_VARIANCE] * 3 + [0.0])'
  : the observed diagonal entries (0, 1, 5) are overwritten by the EKF's blocks on every fill before the covariance is sent
  ? '- self._cov = np.diag([0.0, 0.0] + [self.UNOBSERVED_VARIANCE] * 3 + [0.0]) / + self._cov = np.diag([0.0, 0.0] + [self.UNOBSERVED_VARIANCE] * 3 + [1.0])'
  : the observed diagonal entries (0, 1, 5) are overwritten by the EKF's blocks on every fill before the covariance is sent
evaluate:
  '- out = est.update(frame, defer_fits=True) / + out = est.update(frame, defer_fits=None)': 'the window and marker fits (advance_fits) never touch the EKF''s state: the same speeds, only slower (the comment
    in estimated_speeds)'
  '- out = est.update(frame, defer_fits=True) / + out = est.update(frame, )': 'the window and marker fits (advance_fits) never touch the EKF''s state: the same speeds, only slower (the comment in estimated_speeds)'
  '- out = est.update(frame, defer_fits=True) / + out = est.update(frame, defer_fits=False)': 'the window and marker fits (advance_fits) never touch the EKF''s state: the same speeds, only slower (the comment
    in estimated_speeds)'
  '- if math.isfinite(u) and math.isfinite(out.stamp_s): / + if math.isfinite(u) or math.isfinite(out.stamp_s):': the estimator returns no estimate with a non-finite stamp (dropped_invalid) or a non-finite
    state (it restarts), so both are finite or neither is read
  ? '- config = load_ros_parameters(''estimator_node.yaml'', ''estimator'')[''estimator_config''] / + config = load_ros_parameters(''estimator_node.yaml'', None)[''estimator_config'']'
  : 'estimator_node.yaml holds one node, estimator: None takes the only one'
  ? '- config = load_ros_parameters(''estimator_node.yaml'', ''estimator'')[''estimator_config''] / + config = load_ros_parameters(''estimator_node.yaml'', )[''estimator_config'']'
  : 'estimator_node.yaml holds one node, estimator: None takes the only one'
  ? '- t, speed = np.asarray(t, float), np.abs(np.asarray(speed, float)) / + t, speed = np.asarray(t, None), np.abs(np.asarray(speed, float))'
  : 'the series are floats (or JSON numbers): without a dtype numpy keeps their values, and every use compares them or converts with float()'
  ? '- t, speed = np.asarray(t, float), np.abs(np.asarray(speed, float)) / + t, speed = np.asarray(t, ), np.abs(np.asarray(speed, float))'
  : 'the series are floats (or JSON numbers): without a dtype numpy keeps their values, and every use compares them or converts with float()'
  ? '- t, speed = np.asarray(t, float), np.abs(np.asarray(speed, float)) / + t, speed = np.asarray(t, float), np.abs(np.asarray(speed, None))'
  : 'the series are floats (or JSON numbers): without a dtype numpy keeps their values, and every use compares them or converts with float()'
  ? '- t, speed = np.asarray(t, float), np.abs(np.asarray(speed, float)) / + t, speed = np.asarray(t, float), np.abs(np.asarray(speed, ))'
  : 'the series are floats (or JSON numbers): without a dtype numpy keeps their values, and every use compares them or converts with float()'
  '- duration = float(t[-1] - t[0]) if t.size > 1 else 0.0 / + duration = float(t[-1] - t[0]) if t.size >= 1 else 0.0': a single time gives t[-1] - t[0] = 0.0, the duration the else gives
  '- t_truth = np.asarray(traj[''t_s''], float) / + t_truth = np.asarray(traj[''t_s''], None)': 'the series are floats (or JSON numbers): without a dtype numpy keeps their values, and every use compares
    them or converts with float()'
  '- t_truth = np.asarray(traj[''t_s''], float) / + t_truth = np.asarray(traj[''t_s''], )': 'the series are floats (or JSON numbers): without a dtype numpy keeps their values, and every use compares them
    or converts with float()'
  ? '- ref_t, ref_u, reference = t_truth + origin, np.asarray(traj[''u_mps''], float), ''truth'' / + ref_t, ref_u, reference = t_truth + origin, np.asarray(traj[''u_mps''], None), ''truth'''
  : 'the series are floats (or JSON numbers): without a dtype numpy keeps their values, and every use compares them or converts with float()'
  ? '- ref_t, ref_u, reference = t_truth + origin, np.asarray(traj[''u_mps''], float), ''truth'' / + ref_t, ref_u, reference = t_truth + origin, np.asarray(traj[''u_mps''], ), ''truth'''
  : 'the series are floats (or JSON numbers): without a dtype numpy keeps their values, and every use compares them or converts with float()'
  '- truth = json.loads(candidate.read_text(encoding=''utf-8'')) / + truth = json.loads(candidate.read_text(encoding=None))': None is the locale's encoding, UTF-8 on every machine the project runs on (Python's
    C-locale coercion included); a Latin-1 locale would tell them apart
  '- truth = json.loads(candidate.read_text(encoding=''utf-8'')) / + truth = json.loads(candidate.read_text(encoding=''UTF-8''))': 'codec names are case-insensitive: the same codec'
