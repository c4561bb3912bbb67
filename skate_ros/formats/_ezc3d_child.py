"""Run as a script (never imported by the package): read one C3D file with ezc3d and save what
skate_ros needs as an .npz, so that a crash, a hang or a runaway allocation inside ezc3d kills
this child process only.

Usage: python _ezc3d_child.py IN.c3d OUT.npz TIMEOUT_S MEMORY_BYTES

It arms its own alarm (the default SIGALRM action ends the process even while ezc3d holds the
interpreter) and caps its address space. Exit 0 = OUT written; 3 = ezc3d refused the file, the
reason on stderr.
"""
import math
import resource
import signal
import sys


def main(argv):
    src, out, timeout_s, memory = argv[1], argv[2], float(argv[3]), int(argv[4])
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    signal.alarm(max(1, math.ceil(timeout_s)))
    if memory > 0:
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
    import numpy as np
    import ezc3d
    try:
        c = ezc3d.c3d(src)
        arrays = {'points': np.asarray(c['data']['points'], dtype=float),
                  'residuals': np.asarray(c['data']['meta_points']['residuals'], dtype=float),
                  'analogs': np.asarray(c['data']['analogs'], dtype=float),
                  'header_first_frame': np.asarray(int(c['header']['points']['first_frame']))}
        for group, params in c['parameters'].items():
            if not isinstance(params, dict):
                continue
            for name, param in params.items():
                if name.startswith('__') or not isinstance(param, dict) or 'value' not in param:
                    continue
                value = param['value']
                if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
                    arr = np.asarray([str(v) for v in value], dtype=str)
                else:
                    arr = np.asarray(value, dtype=float).reshape(-1)
                arrays[f'param/{group}/{name}'] = arr
        np.savez(out, **arrays)
    except MemoryError:
        print('ezc3d ran out of the memory allowed to the C3D reader', file=sys.stderr)
        return 3
    except Exception as exc:  # ezc3d raises bare RuntimeError/IOError/ValueError
        print(f'{type(exc).__name__}: {exc}', file=sys.stderr)
        return 3
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
