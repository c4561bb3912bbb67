"""firmware/skate_wearable.c compiled with the system C compiler and fed what the Python
encoder writes: the same fields come out; corrupt, truncated, duplicated, reordered and
noise-prefixed streams give no false level, resynchronise, and every CRC error is counted."""
from __future__ import annotations

import random
import socket
import subprocess
import time

import pytest

from skate_ros.wearable import frame as fr
from skate_ros.wearable import host

from wearable_receiver import built_receiver, frames, run_on_bytes, stats


@pytest.fixture(scope='module')
def exe():
    return built_receiver()


def sample_frames(n: int, seed: int = 7) -> list[fr.Frame]:
    rng = random.Random(seed)
    out = []
    for k in range(n):
        ttw = rng.choice([None, 0.0, rng.uniform(0, 5), 700.0])   # 700 s saturates
        age = rng.choice([None, 0.0, rng.uniform(0, 0.5), 70.0])
        out.append(fr.Frame(seq=(65530 + k) & 0xFFFF,       # through the wrap at 65535
                            level=rng.randrange(4), condition=rng.randrange(8),
                            time_to_wobble_s=ttw, age_s=age, repeat=rng.random() < 0.5))
    return out


def expected(f: fr.Frame) -> dict[str, int]:
    """The fields as coded on the wire (the Python decoder's reading of the same bytes)."""
    d = fr.decode(fr.encode(f))
    code = (lambda x, unit: 0xFFFF if x is None else round(x / unit))
    return {'seq': d.seq, 'level': d.level, 'condition': d.condition,
            'ttw_cs': code(d.time_to_wobble_s, fr.TTW_UNIT_S), 'age_ms': code(d.age_s, 1e-3),
            'flags': 1 if d.repeat else 0}


def stream(fs) -> bytes:
    return b''.join(fr.cobs_packet(fr.encode(f)) for f in fs)


def fields(decoded: dict[str, int]) -> dict[str, int]:
    return {k: decoded[k] for k in ('seq', 'level', 'condition', 'ttw_cs', 'age_ms', 'flags')}


def test_crc_is_ccitt_false():
    assert fr.crc16(b'123456789') == 0x29B1   # the catalogue's check value
    assert fr.FRAME_SIZE <= 20 and len(fr.cobs_packet(bytes(fr.FRAME_SIZE))) == 16


def test_python_frames_decode_to_the_same_fields_in_c(exe):
    fs = sample_frames(300)
    lines = run_on_bytes(exe, stream(fs))
    got = [fields(f) for f in frames(lines)]
    assert got == [expected(f) for f in fs]
    s = stats(lines)
    assert s['frames'] == 300 and s['crc_errors'] == 0 and s['old_frames'] == 0
    # saturation and "none" as documented: 700 s of time to wobble is 0xFFFE, None 0xFFFF
    assert expected(fr.Frame(1, 0, 0, 700.0, None))['ttw_cs'] == 0xFFFE


def test_every_crc_error_is_counted_and_gives_no_level(exe):
    fs = sample_frames(200, seed=11)
    rng = random.Random(3)
    bad = set(rng.sample(range(len(fs)), 40))
    data = b''
    for k, f in enumerate(fs):
        raw = bytearray(fr.encode(f))
        if k in bad:   # one bit flipped after the CRC was computed: the framing stays intact
            raw[rng.randrange(fr.FRAME_SIZE)] ^= 1 << rng.randrange(8)
        data += fr.cobs_packet(bytes(raw))
    lines = run_on_bytes(exe, data)
    assert stats(lines)['crc_errors'] == len(bad)
    assert [fields(f) for f in frames(lines)] == [expected(f) for k, f in enumerate(fs)
                                                  if k not in bad]
    for k in bad:   # the Python side refuses the same bytes
        raw = bytearray(fr.encode(fs[k]))
        raw[0] ^= 0x80
        with pytest.raises(fr.FrameError):
            fr.decode(bytes(raw))


def _only_sent(lines, fs) -> None:
    """Every frame the receiver took is one that was sent, field for field, in order."""
    sent = {expected(f)['seq']: expected(f) for f in fs}
    got = [fields(f) for f in frames(lines)]
    assert all(g == sent.get(g['seq']) for g in got), 'a frame that was never sent'
    order = [list(sent).index(g['seq']) for g in got]
    assert order == sorted(order), 'an older frame taken after a newer one'


def test_noise_truncation_and_random_corruption_resynchronise(exe):
    fs = sample_frames(400, seed=5)
    rng = random.Random(9)
    packets = [bytearray(fr.cobs_packet(fr.encode(f))) for f in fs]
    damaged = set()
    for k in rng.sample(range(len(fs) - 1), 120):
        p = packets[k]
        how = rng.randrange(3)
        if how == 0:                      # truncated: the tail lost, the delimiter kept
            del p[rng.randrange(1, len(p) - 1):-1]
        elif how == 1:                    # a byte overwritten (a zero splits the packet)
            p[rng.randrange(len(p) - 1)] = rng.randrange(256)
        else:                             # noise burst inserted
            at = rng.randrange(len(p))
            p[at:at] = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 30)))
        damaged.add(k)
    noise = bytes(rng.randrange(256) for _ in range(500))   # a line picked up mid-stream
    lines = run_on_bytes(exe, noise + b''.join(packets))
    _only_sent(lines, fs)
    got = {f['seq'] for f in frames(lines)}
    intact = {expected(f)['seq'] for k, f in enumerate(fs)
              if k not in damaged and k - 1 not in damaged and k > 0}
    # resynchronised: every intact packet after an intact one decodes (a damaged one can
    # swallow at most the packet that follows it, by a lost delimiter)
    assert intact <= got
    s = stats(lines)
    thrown = sum(s[k] for k in ('cobs_errors', 'length_errors', 'crc_errors', 'magic_errors',
                                'version_errors', 'field_errors'))
    assert thrown >= 1 and s['frames'] == len(got)


def test_duplicated_and_reordered_frames_are_not_levels(exe):
    fs = [fr.Frame(seq=k, level=k % 4, condition=0, time_to_wobble_s=None, age_s=0.01)
          for k in range(1, 41)]
    order = list(range(40))
    order[10], order[11] = order[11], order[10]          # reordered pair
    order[20:20] = [19, 19, 5]                           # duplicates, and a late old one
    lines = run_on_bytes(exe, stream([fs[i] for i in order]))
    seqs = [f['seq'] for f in frames(lines)]
    assert seqs == sorted(set(seqs))
    assert seqs == [k + 1 for k in range(40) if k != 10]   # seq 11 came after 12: old
    assert stats(lines)['old_frames'] == 4
    # a sender that restarts far back (beyond the reorder window) is taken again
    again = [fr.Frame(seq=k, level=1, condition=2, time_to_wobble_s=1.0, age_s=0.0)
             for k in (1000, 1001, 3, 4)]
    assert [f['seq'] for f in frames(run_on_bytes(exe, stream(again)))] == [1000, 1001, 3, 4]


def test_udp_datagrams_decode_and_bad_ones_are_counted(exe):
    proc = subprocess.Popen([str(exe), 'udp', '0', '127.0.0.1'], stdout=subprocess.PIPE,
                            text=True)
    try:
        kind, info = host.parse_line(proc.stdout.readline())
        assert kind == 'listening'
        fs = sample_frames(50, seed=2)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for k, f in enumerate(fs):
                raw = fr.encode(f)
                if k % 10 == 3:
                    s.sendto(raw[:-1] + bytes([raw[-1] ^ 1]), ('127.0.0.1', info['port']))
                if k % 10 == 6:
                    s.sendto(raw[:9], ('127.0.0.1', info['port']))        # truncated
                s.sendto(raw, ('127.0.0.1', info['port']))
                time.sleep(0.002)   # loopback UDP drops nothing at this pace
        time.sleep(0.2)
    finally:
        proc.terminate()
        out, _ = proc.communicate(timeout=10)
    lines = [host.parse_line(x) for x in out.splitlines()]
    assert [fields(f) for f in frames(lines)] == [expected(f) for f in fs]
    s = stats(lines)
    assert s['crc_errors'] == 5 and s['length_errors'] == 5


def test_the_decoder_is_portable_c99_with_no_heap_and_only_string_h(tmp_path):
    """Compiled alone, freestanding, as C99 with every warning an error: it includes only
    <stdint.h> and <string.h>, and the only functions it needs from outside are string.h's."""
    import re
    import shutil
    built_receiver()   # the same compiler rule (a skip that fails under CI=true)
    cc = host.compiler()
    obj = tmp_path / 'skate_wearable.o'
    run = subprocess.run([cc, '-std=c99', '-Wall', '-Wextra', '-Wpedantic', '-Werror',
                          '-ffreestanding', '-c', str(host.FIRMWARE / 'skate_wearable.c'),
                          '-o', str(obj)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    sources = ''.join((host.FIRMWARE / f).read_text() for f in ('skate_wearable.c',
                                                               'skate_wearable.h'))
    includes = set(re.findall(r'#include\s+[<"]([^>"]+)[>"]', sources))
    assert includes == {'stdint.h', 'string.h', 'skate_wearable.h'}
    nm = shutil.which('nm')
    assert nm, 'nm (binutils, installed with gcc) is not installed'
    undefined = set(subprocess.run([nm, '-u', str(obj)], capture_output=True, text=True,
                                   check=True).stdout.split()) - {'U'}
    assert undefined <= {'memset', 'memcpy', 'memcmp', 'memmove'}, undefined
