"""Regenerate the analysis test sessions ``case_*.c3d`` (simulated rider, trial 5, 6 s, 120 Hz,
0.5 mm marker noise, 1 N force noise).

What each case holds is written only in ``test/core/identification/test_analysis.py`` (``CASES``), so that the
file names and this script give nothing away. Run from the repository root:

    ./skate exec python test/data/analysis/make_cases.py [case_x ...]   # default: all
"""
from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / 'core'))


def main() -> int:
    from skate_ros.formats import write_session
    from test_analysis import CASES, simulate_case

    names = sys.argv[1:] or list(CASES)
    for name in names:
        case = CASES[name]
        sim = simulate_case(case)
        path = HERE / f'{name}.c3d'
        write_session(sim.session, path)
        print(f'{path.name}: {len(sim.session)} frames, {path.stat().st_size} bytes')
    return 0


if __name__ == '__main__':
    sys.exit(main())
