"""A recorded bag into the viewer, on the bag's own stamps (a timeline to scrub).

Every message is decoded with the rosbags typestore (formats/cdr.py) and handed to the
:class:`~skate_ros.view.feed.Feed` the live node uses. Panes whose topics the bag lacks (an
older recording, a replay of markers only) say so; the others show what it holds.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from skate_ros.core.errors import FormatError
from skate_ros.formats import BagReader, cdr
from . import layout
from .feed import Feed, status_values

TRUTH_SUFFIX = '.truth.json'


def truth_row(bag: Path) -> tuple[dict[str, float] | None, Path | None]:
    """The Table 1 row of ``<bag>.truth.json`` beside the bag (or beside the .mcap's bag
    directory), and its path; (None, None) if there is none or it holds no row."""
    bag = Path(bag)
    stem = bag.name[:-len(bag.suffix)] if bag.suffix else bag.name
    for candidate in (bag.with_name(stem + TRUTH_SUFFIX),
                      bag.parent.with_name(bag.parent.name + TRUTH_SUFFIX)):
        if candidate.is_file():
            try:
                row = json.loads(candidate.read_text(encoding='utf-8'))['table1_row']
                return {k: float(row[k]) for k in layout.TABLE1_KEYS}, candidate
            except (OSError, ValueError, KeyError, TypeError):
                return None, None
    return None, None


def recorded_weight(reader: BagReader, diagnostics: str) -> float | None:
    """The W_s the recorded wobble monitor ran with (its /diagnostics), if the bag says."""
    if diagnostics not in reader.topics:
        return None
    for m in reader.messages([diagnostics]):
        msg = cdr.deserialize(m.msg_type, m.data)
        for status in msg.status:
            if status.name.endswith('wobble_monitor'):
                try:
                    w_s = float(status_values(status).get('somatosensory_weight', 'nan'))
                except ValueError:
                    continue
                if math.isfinite(w_s):
                    return w_s
    return None


def open_bag(path: Path) -> BagReader:
    reader = BagReader(path)
    if not reader.topics:
        raise FormatError(f'{path}: no ROS 2 topics in this bag')
    return reader


def play(reader: BagReader, feed: Feed) -> int:
    """Every message the viewer draws, in the bag's order; the number handed to the feed."""
    wanted = [t for t in feed.handlers if t in reader.topics]
    n = 0
    for m in reader.messages(wanted):
        try:
            msg = cdr.deserialize(m.msg_type, m.data)
        except Exception:   # a damaged message: the rest of the bag is still shown
            continue
        feed.message(m.topic, msg, m.log_time_ns)
        n += 1
    return n
