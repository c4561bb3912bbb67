"""The viewer's entity paths and the blueprint that lays out its panes (Rerun).

Each path is named for what it holds. Panes and the topics they are drawn from:

- ``world/...``: the 3D view in the world frame (REP-103, metres): the markers as measured
  (/mocap/markers), the board as estimated (deck, casters at their wheel angles, velocity,
  trace: /board/odometry and /board/wheel_angles);
- ``speed/...``: speed with Model 2's wobble speed and Model 1's critical speed
  (/board/odometry, /wobble/margins); ``margins/...`` the pole margins (/wobble/margins);
- ``warning/...``: the warning level (a band coloured OK / WARN / ERROR / STALE) and the time to
  wobble (/rider/warning);
- ``table1/<entry>/...``: each Table 1 entry, its 1-sigma band and the truth (/board/sine_fit,
  the truth JSON beside a bag);
- ``model2/...``: Model 2's poles at the current speed, the wobble mode marked;
- ``events/...``: every warning level change and every node's diagnostic level change.
"""
from __future__ import annotations

from typing import Iterable

# --- entity paths --------------------------------------------------------------------------
MARKERS = 'world/markers'
DECK = 'world/board/deck'
CASTERS = 'world/board/casters'
VELOCITY = 'world/board/velocity'
TRACE = 'world/board/trace'
SPEED = 'speed/speed'
WOBBLE_SPEED = 'speed/wobble_speed'
CRITICAL_SPEED = 'speed/critical_speed'
MODEL1_MARGIN = 'margins/model1_margin'
MODEL2_MARGIN = 'margins/model2_margin'
WARNING_LEVEL = 'warning/level'
TIME_TO_WOBBLE = 'warning/time_to_wobble'
POLES = 'model2/poles'
WOBBLE_POLE = 'model2/wobble_pole'
POLE_AXES = 'model2/axes'
WARNING_EVENTS = 'events/warning'
DIAGNOSTIC_EVENTS = 'events/diagnostics'
NOTES = 'notes'

# Table 1 entries as a person reads them (the truth JSON's keys): phases and amplitudes in
# degrees; /board/sine_fit carries them in radians (SINE_FIT_KEYS' order).
TABLE1_KEYS = ('f_hz', 'phi1_deg', 'phi2_deg', 'phiF_deg', 'A1_deg', 'A2_deg', 'FA_N', 'TA_Nm')
TABLE1_PARTS = ('estimate', 'minus_sigma', 'plus_sigma', 'truth')


def table1_path(key: str, part: str) -> str:
    return f'table1/{key}/{part}'


# pane -> (title, origin, the topic keys (config/topics.yaml) it is drawn from)
PANES = {
    'board': ('board, world frame (m)', 'world', ('markers', 'odometry', 'wheel_angles')),
    'speed': ('speed, wobble speed, critical speed (m/s)', 'speed',
              ('odometry', 'wobble_margins')),
    'warning': ('rider warning level (0 OK, 1 WARN, 2 ERROR, 3 STALE)', WARNING_LEVEL,
                ('rider_warning',)),
    'margins': ('pole margins: real part of the least stable pole (1/s)', 'margins',
                ('wobble_margins',)),
    'time_to_wobble': ('time to wobble speed (s)', TIME_TO_WOBBLE, ('rider_warning',)),
    'table1': ('Table 1 row, 1-sigma band, truth', 'table1', ('sine_fit',)),
    'poles': ('Model 2 poles at the current speed (Re right, Im up, 1/s)', 'model2',
              ('odometry',)),
    'events': ('warning and diagnostic level changes', 'events',
               ('rider_warning', 'diagnostics')),
}


def entity_paths(with_truth: bool) -> list[str]:
    """Every entity a full bag fills (the truth only where a truth JSON is beside it)."""
    paths = [MARKERS, DECK, CASTERS, VELOCITY, TRACE, SPEED, WOBBLE_SPEED, CRITICAL_SPEED,
             MODEL1_MARGIN, MODEL2_MARGIN, WARNING_LEVEL, TIME_TO_WOBBLE, POLES, WOBBLE_POLE,
             WARNING_EVENTS, DIAGNOSTIC_EVENTS]
    parts = TABLE1_PARTS if with_truth else TABLE1_PARTS[:3]
    paths += [table1_path(k, p) for k in TABLE1_KEYS for p in parts]
    return paths


def missing_panes(topics: dict[str, str], present: Iterable[str]) -> dict[str, list[str]]:
    """pane -> the topic names it lacks, for panes none of whose topics is ``present``."""
    present = set(present)
    out = {}
    for pane, (_, _, keys) in PANES.items():
        names = [topics[k] for k in keys]
        if not any(n in present for n in names):
            out[pane] = names
    return out


def blueprint(missing: dict[str, list[str]] | None = None):
    """The shipped layout: 3D, pole map and events on the left; the time series on the right.
    A pane in ``missing`` is shown as a note that names the topics it lacks."""
    import rerun.blueprint as rrb

    missing = missing or {}

    def pane(key: str, make):
        title, origin, _ = PANES[key]
        if key in missing:
            return rrb.TextDocumentView(origin=f'{NOTES}/{key}', name=f'{title}: no data')
        return make(title, origin)

    def series(title: str, origin: str):
        return rrb.TimeSeriesView(origin=origin, name=title)

    table = pane('table1', lambda title, origin: rrb.Grid(
        *[rrb.TimeSeriesView(origin=f'table1/{k}', name=k) for k in TABLE1_KEYS],
        grid_columns=4, name=title))
    left = rrb.Vertical(
        pane('board', lambda title, origin: rrb.Spatial3DView(origin=origin, name=title)),
        rrb.Horizontal(
            pane('poles', lambda title, origin: rrb.Spatial2DView(origin=origin, name=title)),
            pane('events', lambda title, origin: rrb.TextLogView(origin=origin, name=title))),
        row_shares=[3, 2])
    right = rrb.Vertical(
        pane('speed', series), pane('warning', series),
        rrb.Horizontal(pane('margins', series), pane('time_to_wobble', series)),
        table, row_shares=[3, 1, 2, 3])
    return rrb.Blueprint(rrb.Horizontal(left, right, column_shares=[1, 1]),
                         collapse_panels=True)


def missing_note(pane: str, topics: list[str]) -> str:
    title = PANES[pane][0]
    return (f'No data for "{title}": the recording has no {" or ".join(topics)}. '
            'The other panes show what it holds.')
