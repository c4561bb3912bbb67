"""The archive tests' sessions: 8 short simulated sessions in the four formats (one of each
with viscous rolling resistance, one clean) and one file that cannot be read."""
from __future__ import annotations

import json
from pathlib import Path

from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.formats import write_session

DURATION_S = 3.0
RATE_HZ = 120.0
VISCOUS = {'kind': 'rolling_resistance_viscous', 'parameters': {'c_v': 2.0}}
# name -> (seed, effects): one of each format with viscous rolling resistance, one clean.
SESSIONS = {
    'rider_a/s1.c3d': (1, [VISCOUS]), 'rider_a/s2.csv': (2, [VISCOUS]),
    'rider_a/s3.mcap': (3, [VISCOUS]), 'rider_a/bag4': (4, [VISCOUS]),
    'rider_b/s5.c3d': (5, []), 'rider_b/s6.csv': (6, []), 'rider_b/s7.mcap': (7, []),
    'rider_b/bag8': (8, []),
}
BAD = 'rider_b/broken.c3d'   # not a C3D file: every job on it must give an error row




def make_archive(root: Path) -> Path:
    """Write the sessions under ``root`` (with a truth JSON beside each, as `skate-ros
    simulate` does: not a session) and return ``root``."""
    for name, (seed, effects) in SESSIONS.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        sim = simulate_session(RiderParams.from_config(
            trial=5, duration_s=DURATION_S, rate_hz=RATE_HZ, seed=seed,
            effects=[json.dumps(e) for e in effects]))
        write_session(sim.session, path)
        path.with_name(path.name.split('.')[0] + '.truth.json').write_text('{}')
    (root / BAD).write_bytes(b'this is not a C3D file\n' * 20)
    return root
