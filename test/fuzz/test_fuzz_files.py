"""Property-based fuzzing of every file the project reads: real C3D, CSV and MCAP/bag files,
mutated (truncated, bytes flipped, fields overwritten with edge values), must give a session or
one of the project's own errors (skate_ros.core.errors), in bounded time; never another
exception, a crash or a hang.

C3D goes through a worker process (isolated.py): ezc3d is C++, and a segfault or an endless loop
must fail the example, not kill pytest. CSV and MCAP readers are pure Python and run here, under
pytest-timeout. Example counts keep the whole module near 60 s on the 2-core test machine.
"""
from __future__ import annotations

import itertools
import math
import struct
from pathlib import Path

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from skate_ros.core.errors import SkateError
from skate_ros.core.interfaces import Session
from skate_ros.formats import BagReader, read_session, write_session

from formats.session_factory import make_session
from fuzz.isolated import IsolatedReader, config_with

# derandomized: the same examples in every run (CI), no shrinking (a failure is reported as
# drawn, in bounded time)
FUZZ = settings(deadline=None, derandomize=True, database=None,
                phases=(Phase.explicit, Phase.generate),
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow, HealthCheck.data_too_large])
# ezc3d's child limit inside the worker, and the worker's own (a 'hang' is beyond both)
C3D_CHILD_LIMIT_S = 3.0
WORKER_LIMIT_S = 20.0

EDGE_INTS = [0, 1, 2, 0x7F, 0x80, 0xFF, 0x7FFF, 0x8000, 0xFFFF, 0x7FFFFFFF, 0xFFFFFFFF]
EDGE_FLOATS = [0.0, -1.0, 1e9, -1e9, 1e38, math.nan, math.inf, -math.inf, 1e-30]


def _edge_bytes():
    ints = st.sampled_from(EDGE_INTS).flatmap(lambda v: st.sampled_from(
        [struct.pack('<B', v & 0xFF), struct.pack('<H', v & 0xFFFF),
         struct.pack('<I', v & 0xFFFFFFFF), struct.pack('>H', v & 0xFFFF),
         struct.pack('<Q', v)]))
    floats = st.sampled_from(EDGE_FLOATS).map(lambda x: struct.pack('<f', x))
    return st.one_of(ints, floats, st.binary(min_size=1, max_size=8))


@st.composite
def mutations(draw, size: int, hot: list[int]):
    """A list of (kind, offset, payload): truncations, bit flips, overwrites. ``hot`` offsets
    (header fields, parameter data, record lengths) are drawn half of the time."""
    where = st.one_of(st.integers(0, max(size - 1, 0)),
                      st.sampled_from(hot) if hot else st.integers(0, max(size - 1, 0)))
    one = st.one_of(
        st.tuples(st.just('cut'), st.integers(0, max(size - 1, 0)), st.just(b'')),
        st.tuples(st.just('flip'), where, st.integers(1, 255).map(lambda m: bytes([m]))),
        st.tuples(st.just('put'), where, _edge_bytes()))
    return draw(st.lists(one, min_size=1, max_size=4))


def mutate(data: bytes, edits) -> bytes:
    out = bytearray(data)
    for kind, at, payload in edits:
        if kind == 'cut':
            del out[at:]
        elif at < len(out):
            if kind == 'flip':
                out[at] ^= payload[0]
            else:
                out[at:at + len(payload)] = payload
    return bytes(out)


class Files:
    """Unique paths for the examples (hypothesis runs many examples per test function)."""

    def __init__(self, root: Path):
        self.root, self._n = root, itertools.count()

    def path(self, name: str) -> Path:
        d = self.root / f'ex{next(self._n)}'
        d.mkdir()
        return d / name


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    return Files(tmp_path_factory.mktemp('fuzz'))


@pytest.fixture(scope='module')
def originals(tmp_path_factory):
    """Real files of each format, written by the project's writers (ezc3d, mcap)."""
    root = tmp_path_factory.mktemp('orig')
    s = make_session(n=120)
    out = {}
    for name in ('s.c3d', 's.csv', 'bag'):
        write_session(s, root / name)
        out[name] = root / name
    return out


@pytest.fixture(scope='module')
def c3d_hot(originals):
    """Offsets of the C3D fields a reader trusts: the header words and every byte of the
    parameter section (record heads, types, dimensions, data), from the C3D layout."""
    data = originals['s.c3d'].read_bytes()
    param_start = (data[0] - 1) * 512
    param_end = param_start + data[param_start + 2] * 512
    return [0, 1, 2, 4, 6, 8, 10, 12, 16, 18, 20] + list(range(param_start, param_end))


@pytest.fixture(scope='module')
def worker(tmp_path_factory):
    with IsolatedReader(WORKER_LIMIT_S,
                        config_with(tmp_path_factory.mktemp('cfg'), C3D_CHILD_LIMIT_S)) as w:
        yield w


def assert_only_own_errors(answer: dict) -> None:
    assert answer['outcome'] in ('ok', 'error'), answer
    if answer['outcome'] == 'error':
        assert answer['message']  # an error says what is wrong


@pytest.mark.timeout(180)
@settings(FUZZ, max_examples=30)
@given(data=st.data())
def test_mutated_c3d_gives_a_session_or_a_format_error(worker, files, originals, c3d_hot, data):
    src = originals['s.c3d'].read_bytes()
    edits = data.draw(mutations(len(src), c3d_hot))
    path = files.path('m.c3d')
    path.write_bytes(mutate(src, edits))
    answer = worker.read('session', path)
    assert_only_own_errors(answer)
    if answer['outcome'] == 'error':
        assert str(path) in answer['message']  # the error names the file


@pytest.mark.timeout(180)
@settings(FUZZ, max_examples=25)
@given(data=st.data())
def test_truncated_c3d_gives_every_frame_or_a_format_error(worker, files, originals, data):
    """A cut file holds fewer frames than it declares: it must not read as a shorter session
    (ezc3d reads what is there without a word, segfaults or loops, by where the cut falls)."""
    src = originals['s.c3d'].read_bytes()
    cut = data.draw(st.integers(0, len(src) - 1))
    path = files.path('cut.c3d')
    path.write_bytes(src[:cut])
    answer = worker.read('session', path)
    assert_only_own_errors(answer)
    if answer['outcome'] == 'ok':
        assert answer['frames'] == 120  # only the padding after the last frame was cut


def _check_session(session: Session) -> None:
    """A session that reads is one every consumer can use: finite advancing times at a
    plausible rate, no infinities, the spread of a board (config/formats.yaml session.*)."""
    import numpy as np
    from skate_ros.formats.settings import session_params
    params = session_params()
    assert 0 < session.rate_hz <= params.max_rate_hz
    assert np.isfinite(session.t).all()
    if len(session) > 1:
        assert np.median(np.diff(session.t)) > 0
    assert not np.isinf(session.markers).any() and not np.isinf(session.force_n).any()
    m = session.markers
    pairs = np.array([np.linalg.norm(m[:, a] - m[:, b], axis=1)
                      for a in range(m.shape[1]) for b in range(a + 1, m.shape[1])])
    seen = np.isfinite(pairs).any(axis=0)  # frames where at least one pair is visible
    widest = np.nanmax(pairs[:, seen], axis=0) if seen.any() else np.empty(0)
    if widest.size:
        lo, hi = params.board_extent_m
        assert lo <= np.median(widest) <= hi


CSV_EDGE = ['', 'nan', 'inf', '-inf', '1e400', '9' * 30, '-1', str(2**63), '0x10', 'abc',
            '1e300', '-0', ' ', '1,2', '#', '\x00', 'é']
# edge values by column: frame numbers (int64, uint32 on the topic), times, coordinates
CSV_COLUMN_EDGE = {0: ['0', '-1', '1e300', 'nan', '1e9', '0.0'],
                   1: [str(2**63), str(2**64), str(2**32), '-1', '1.5', '', '0']}


@pytest.mark.timeout(120)
@settings(FUZZ, max_examples=60)
@given(data=st.data())
def test_mutated_csv_gives_a_session_or_a_format_error(files, originals, data):
    text = originals['s.csv'].read_text()
    lines = text.split('\n')
    kind = data.draw(st.sampled_from(['cell', 'bytes', 'header']))
    if kind == 'bytes':
        raw = text.encode()
        out = mutate(raw, data.draw(mutations(len(raw), [0, 20, 40, len(lines[0]) + 1])))
    elif kind == 'header':
        key = data.draw(st.sampled_from(['rate_hz', 'units', 'force_label']))
        value = data.draw(st.sampled_from(CSV_EDGE + ['mm', 'cm', 'm', '120', '0']))
        head = ', '.join(p if not p.strip().startswith(key) else f' {key}={value}'
                         for p in lines[0].split(','))
        out = '\n'.join([head] + lines[1:]).encode('utf-8')
    else:
        for _ in range(data.draw(st.integers(1, 3))):
            r = data.draw(st.integers(2, len(lines) - 2))
            cells = lines[r].split(',')
            # t_s and frame half of the time: the columns every consumer trusts most
            c = data.draw(st.one_of(st.integers(0, 1), st.integers(0, len(cells) - 1)))
            cells[c] = data.draw(st.sampled_from(CSV_COLUMN_EDGE.get(c, CSV_EDGE)))
            lines[r] = ','.join(cells)
        out = '\n'.join(lines).encode('utf-8')
    path = files.path('m.csv')
    path.write_bytes(out)
    try:
        _check_session(read_session(path))
    except SkateError as exc:
        assert str(path) in str(exc)


@pytest.fixture(scope='module')
def mcap_hot(originals):
    """Record starts (opcode and length fields) of the bag's MCAP file."""
    from mcap.stream_reader import StreamReader
    mcap = next(originals['bag'].glob('*.mcap'))
    hot, pos = [], 8
    with open(mcap, 'rb') as f:
        for _ in StreamReader(f, emit_chunks=True).records:
            hot += [pos, pos + 1, pos + 5, pos + 9, pos + 17]
            pos = f.tell()
    return hot


def _copy_bag(src: Path, dst: Path, mcap_bytes: bytes | None = None,
              meta_bytes: bytes | None = None) -> Path:
    dst.mkdir()
    mcap = next(src.glob('*.mcap'))
    (dst / mcap.name).write_bytes(mcap.read_bytes() if mcap_bytes is None else mcap_bytes)
    meta = (src / 'metadata.yaml').read_bytes()
    (dst / 'metadata.yaml').write_bytes(meta if meta_bytes is None else meta_bytes)
    return dst


def _read_bag_every_way(bag: Path, files: Files) -> None:
    from skate_ros.formats.bag_repair import repair_bag
    for attempt in (lambda: sum(1 for _ in BagReader(bag).messages()),
                    lambda: _check_session(read_session(bag)),
                    lambda: repair_bag(bag, files.path('fixed'))):
        try:
            attempt()
        except SkateError:
            pass


@pytest.mark.timeout(180)
@settings(FUZZ, max_examples=30)
@given(data=st.data())
def test_mutated_bag_gives_messages_or_a_format_error(files, originals, mcap_hot, data):
    src = originals['bag']
    mcap = next(src.glob('*.mcap')).read_bytes()
    meta = (src / 'metadata.yaml').read_bytes()
    if data.draw(st.booleans()):
        bag = _copy_bag(src, files.path('bag'), mcap_bytes=mutate(
            mcap, data.draw(mutations(len(mcap), mcap_hot))))
    else:
        bag = _copy_bag(src, files.path('bag'), meta_bytes=mutate(
            meta, data.draw(mutations(len(meta), []))))
    _read_bag_every_way(bag, files)
