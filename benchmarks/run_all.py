"""Run every benchmark (speed, memory, accuracy) and print their figures.

`./skate test` runs this with --short. Benchmarks print numbers; they assert nothing about
time, because the machine is shared and noisy. A benchmark that crashes fails the run.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
BENCHMARKS = [
    ['natnet_decode.py'],
    ['estimator_cost.py'],
    ['gc_pauses.py'],
    ['graph_latency.py'],
    ['graph_latency.py', '--processes'],
    ['wearable_latency.py'],
    ['accuracy.py'],
    ['row_coverage.py'],
    ['warnings.py'],
    ['archive.py'],
    ['identification.py'],
]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--short', action='store_true', help='quick versions (the test command)')
    args = ap.parse_args(argv)
    failed = []
    for bench in BENCHMARKS:
        cmd = [sys.executable, str(HERE / bench[0]), *bench[1:]] + (['--short'] if args.short
                                                                  else [])
        print(f"\n=== {' '.join(bench)}{' --short' if args.short else ''} ===", flush=True)
        start = time.monotonic()
        code = subprocess.call(cmd)
        print(f'--- {bench[0]}: exit {code}, {time.monotonic() - start:.1f} s', flush=True)
        if code != 0:
            failed.append(' '.join(bench))
    if failed:
        print(f'benchmarks failed: {failed}')
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
