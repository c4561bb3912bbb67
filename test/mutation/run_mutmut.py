"""mutmut over the modules that decide what the rider is told and what the lab reads.

Usage (from the repository root; builds ``.venv-mutation`` on first use, a few minutes):

    python3 test/mutation/run_mutmut.py                     # every module, 600 s each
    python3 test/mutation/run_mutmut.py frame_gate clock --budget-s 300
    python3 test/mutation/run_mutmut.py --list              # the modules and their tests

Each module is run on its own, in a copy of the tree under ``.mutmut-work/<module>``: mutmut 3
(``requirements-mutation.txt``) mutates that one file (``only_mutate``) and runs only the tests
named for it (``pytest_add_cli_args_test_selection``), on one core at ``nice 15``. A module that
does not finish within its budget is stopped and reported with the mutants not yet checked.
The figures of every module run go to docs/mutations/mutmut.md (a module not run keeps its
section from the previous page). Not part of ``./skate test``: a module takes minutes.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / 'docs' / 'mutations' / 'mutmut.md'
WORK = ROOT / '.mutmut-work'
VENV = ROOT / '.venv-mutation'
EST, WOB = 'skate_ros/core/estimation', 'skate_ros/core/wobble'
T_EST, T_WOB = 'test/core/estimation', 'test/core/wobble'
# module: (source file, the tests that concern it), in the order they are run by default
MODULES: dict[str, tuple[str, list[str]]] = {
    'frame_gate': (f'{EST}/frame_gate.py', [f'{T_EST}/test_frame_gate.py']),
    'wobble_table': (f'{WOB}/wobble_table.py', [f'{T_WOB}/test_wobble_table.py']),
    'warning': (f'{WOB}/warning.py', [f'{T_WOB}/test_warning.py']),
    'csv_session': ('skate_ros/formats/csv_session.py',
                    ['test/formats/test_csv_session.py', 'test/formats/test_session_io.py',
                     'test/formats/test_session_check.py::test_unusable_csv_sessions_are_refused',
                     'test/formats/test_session_check.py::'
                     'test_millimetres_declared_as_metres_in_every_format']),
    'marker_cloud': ('skate_ros/formats/marker_cloud.py',
                     ['test/formats/test_marker_cloud.py', 'test/formats/test_session_io.py']),
    'clock': (f'{EST}/clock.py', [f'{T_EST}/test_clock.py', f'{T_EST}/test_session_clock.py']),
    'convert': ('skate_ros/nodes/convert.py', ['test/nodes/test_convert.py']),
    'evaluate': (f'{WOB}/evaluate.py',
                 [f'{T_WOB}/test_evaluate.py', 'test/cli/test_warn_eval.py']),
    'c3d': ('skate_ros/formats/c3d.py',
            ['test/formats/test_c3d_robust.py', 'test/formats/test_session_io.py']),
    'window_fit': (f'{EST}/window_fit.py',
                   [f'{T_EST}/test_window_fit.py', f'{T_EST}/test_jacobians.py']),
    'ekf': (f'{EST}/ekf.py', [f'{T_EST}/test_ekf.py', f'{T_EST}/test_jacobians.py']),
    'estimator': (f'{EST}/estimator.py', [f'{T_EST}/test_estimator.py']),
}
# what the tests read besides the package and test/ (config/*.yaml through core/params.py,
# docs/ for the pages some tests hold the code to)
ALSO_COPY = ['config/', 'pytest.ini', 'package.xml', 'resource/', 'bags/', 'docs/']
# mutmut's exit codes (mutmut/stats.py status_by_exit_code)
STATUS = {1: 'killed', 3: 'killed', 0: 'survived', 5: 'no tests', 33: 'no tests',
          34: 'skipped', 36: 'timeout', 24: 'timeout', -24: 'timeout', 152: 'timeout',
          255: 'timeout', 37: 'killed', None: 'not checked', -11: 'segfault', -9: 'segfault'}
BEGIN, END = '<!-- module {name}: begin -->', '<!-- module {name}: end -->'


def ensure_venv(venv: Path) -> Path:
    """The project's pinned environment (built by ./skate) plus requirements-mutation.txt."""
    mutmut = venv / 'bin' / 'mutmut'
    env = {**os.environ, 'SKATE_VENV': str(venv)}
    env.pop('PYTHONPATH', None)
    subprocess.run([str(ROOT / 'skate'), 'exec', 'true'], env=env, check=True)
    if not mutmut.exists():
        subprocess.run([str(venv / 'bin' / 'python'), '-m', 'pip', 'install', '-q', '-r',
                        str(ROOT / 'requirements-mutation.txt')], check=True)
    return mutmut


def _copy_tree(dest: Path) -> None:
    files = subprocess.run(['git', 'ls-files', '-co', '--exclude-standard'], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.splitlines()
    for rel in files:
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


def _config(source: str, tests: list[str]) -> str:
    def lines(items: list[str]) -> str:
        return ''.join(f'\n    {x}' for x in items)

    return (f'\n[mutmut]\nsource_paths = skate_ros\nonly_mutate = {source}\n'
            f'pytest_add_cli_args_test_selection ={lines(tests)}\n'
            f'also_copy ={lines(ALSO_COPY)}\n'
            'use_git_change_detection = false\n')


def _environment(venv: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ('PYTHONPATH', 'SKATE_VENV')}
    env.update(PATH=f"{venv / 'bin'}:{env.get('PATH', '')}", AMENT_PREFIX_PATH=str(venv),
               RMW_IMPLEMENTATION=env.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp'),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', MPLBACKEND='Agg')
    return env


def run_module(name: str, mutmut: Path, budget_s: float) -> dict:
    """Run mutmut on ``name`` in a fresh copy; its figures and survivors."""
    source, tests = MODULES[name]
    work = WORK / name
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    _copy_tree(work)
    with open(work / 'setup.cfg', 'a', encoding='utf-8') as f:
        f.write(_config(source, tests))
    env = _environment(mutmut.parent.parent)
    log = work / 'mutmut.log'
    start = time.monotonic()
    with open(log, 'w', encoding='utf-8') as out:
        proc = subprocess.Popen([str(mutmut), 'run', '--max-children', '1'], cwd=work, env=env,
                                stdout=out, stderr=subprocess.STDOUT, start_new_session=True,
                                preexec_fn=lambda: os.nice(15))
        try:
            proc.wait(timeout=budget_s)
            stopped = False
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGTERM)   # the run and the test processes it forked
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
            stopped = True
    elapsed = time.monotonic() - start
    meta = work / 'mutants' / (source + '.meta')
    if not meta.exists() or (proc.returncode != 0 and not stopped):   # the clean run failed
        tail = log.read_text(encoding='utf-8', errors='replace').strip().splitlines()[-15:]
        raise RuntimeError(f'{name}: mutmut left no results (exit {proc.returncode}); '
                           f'{log}:\n' + '\n'.join(tail))
    codes = json.loads(meta.read_text(encoding='utf-8'))['exit_code_by_key']
    counts: dict[str, int] = {}
    survivors = []
    for key, code in sorted(codes.items()):
        status = STATUS.get(code, 'suspicious')
        counts[status] = counts.get(status, 0) + 1
        if status in ('survived', 'no tests'):
            survivors.append((key, status, _diff_line(mutmut, work, env, key)))
    return {'name': name, 'source': source, 'tests': tests, 'counts': counts,
            'total': len(codes), 'survivors': survivors, 'stopped': stopped,
            'elapsed_s': elapsed, 'budget_s': budget_s}


def _diff_line(mutmut: Path, work: Path, env: dict, key: str) -> str:
    """The mutant's changed line(s), ``- old`` / ``+ new``, from ``mutmut show``."""
    shown = subprocess.run([str(mutmut), 'show', key], cwd=work, env=env, capture_output=True,
                           text=True).stdout.splitlines()
    changed = [ln for ln in shown if re.match(r'^[-+](?![-+]{2} )', ln)]
    return ' / '.join(f'{ln[0]} {ln[1:].strip()}' for ln in changed) or '(no diff shown)'


def section(r: dict, equivalent: dict[str, str]) -> str:
    """The module's figures; a mutant no test reaches ("no tests") counts as surviving."""
    c = r['counts']
    alive = c.get('survived', 0) + c.get('no tests', 0)
    listed = sum(1 for _, _, diff in r['survivors'] if diff in equivalent)
    share = 100.0 * (alive - listed) / r['total'] if r['total'] else 0.0
    done = ('stopped at its budget' if r['stopped'] else 'complete')
    other = sum(v for k, v in c.items()
                if k not in ('killed', 'survived', 'no tests', 'timeout', 'not checked'))
    lines = [f"### {r['name']} (`{r['source']}`)", '',
             f"Tests: {', '.join('`' + t + '`' for t in r['tests'])}. Run {done} in "
             f"{r['elapsed_s']:.0f} s of a {r['budget_s']:.0f} s budget.", '',
             '| mutants | killed | survived | no test reaches it | timeout | not checked | other '
             '| equivalent | surviving, not equivalent |',
             '|---|---|---|---|---|---|---|---|---|',
             f"| {r['total']} | {c.get('killed', 0)} | {c.get('survived', 0)} | "
             f"{c.get('no tests', 0)} | {c.get('timeout', 0)} | {c.get('not checked', 0)} | "
             f"{other} | {listed} | {alive - listed} ({share:.1f} %) |"]
    if r['survivors']:
        lines += ['', '| surviving mutant | status | change | equivalent because |',
                  '|---|---|---|---|']
        for key, status, diff in r['survivors']:
            why = equivalent.get(diff, 'not equivalent: a test is missing')
            cell = diff.replace('|', '\\|')
            lines.append(f'| `{key.rsplit(".", 1)[-1]}` | {status} | `{cell}` | {why} |')
    return '\n'.join(lines)


def load_equivalent(name: str) -> dict[str, str]:
    """Survivors examined and found equivalent, by their change (the diff line on the page, so
    that a renumbering of the mutants keeps them): test/mutation/equivalent.yaml."""
    path = Path(__file__).with_name('equivalent.yaml')
    if not path.exists():
        return {}
    import yaml  # (in the project's pins)
    return (yaml.safe_load(path.read_text(encoding='utf-8')) or {}).get(name) or {}


HEAD = """# mutmut over the rider's and the lab's modules

`python3 test/mutation/run_mutmut.py` (see docs/TESTING.md) runs mutmut on each module below
with only its own tests and writes this page. A surviving mutant is either killed by a new test
or listed as equivalent with the reason (`test/mutation/equivalent.yaml`). The target is at most
10 % surviving per module. A module's figures are those of its last run, on a 2-core x86_64
machine shared with other work (one core at nice 15, so the run times vary with the load); a
module not run shows no figures. "No test reaches it": no selected test calls the function, a
survivor too.
"""


def write_page(results: list[dict]) -> None:
    old = PAGE.read_text(encoding='utf-8') if PAGE.exists() else ''
    new = {r['name']: section(r, load_equivalent(r['name'])) for r in results}
    parts = [HEAD]
    for name in MODULES:
        begin, end = BEGIN.format(name=name), END.format(name=name)
        if name in new:
            body = new[name]
        elif begin in old:
            body = old.split(begin, 1)[1].split(end, 1)[0].strip()
        else:
            body = f'### {name} (`{MODULES[name][0]}`)\n\nNot run yet.'
        parts.append(f'{begin}\n{body}\n{end}\n')
    PAGE.write_text('\n'.join(parts), encoding='utf-8')


def read_page() -> list[dict]:
    """The results on the page (for ``--render``: the sections again after test/mutation/
    equivalent.yaml changed, without running mutmut)."""
    text = PAGE.read_text(encoding='utf-8') if PAGE.exists() else ''
    out = []
    for name, (source, _) in MODULES.items():
        begin, end = BEGIN.format(name=name), END.format(name=name)
        if begin not in text:
            continue
        body = text.split(begin, 1)[1].split(end, 1)[0]
        run = re.search(r'^Tests: (.*)\. Run (complete|stopped at its budget) in (\d+) s of a '
                        r'(\d+) s budget\.$', body, re.M)
        if not run:
            continue            # not run yet
        rows = [ln for ln in body.splitlines() if ln.startswith('| ')]
        cells = [c.strip() for c in rows[1].strip('|').split('|')]
        keys = ('total', 'killed', 'survived', 'no tests', 'timeout', 'not checked', 'other')
        figures = dict(zip(keys, (int(c.split()[0]) for c in cells[:7])))
        survivors = []
        for ln in rows[3:]:
            key, status, change = re.match(r'^\| `([^`]*)` \| ([a-z ]+) \| `(.*)` \| .* \|$',
                                           ln).groups()
            survivors.append((key, status, change.replace('\\|', '|')))
        counts = {k: figures[k] for k in keys[1:] if figures[k]}
        out.append({'name': name, 'source': source,
                    'tests': re.findall(r'`([^`]*)`', run.group(1)), 'counts': counts,
                    'total': figures['total'], 'survivors': survivors,
                    'stopped': run.group(2) != 'complete', 'elapsed_s': float(run.group(3)),
                    'budget_s': float(run.group(4))})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('modules', nargs='*', help=f'default: all, in this order: {list(MODULES)}')
    ap.add_argument('--budget-s', type=float, default=600.0, help='per module (default 600)')
    ap.add_argument('--list', action='store_true', help='the modules and their tests')
    ap.add_argument('--render', action='store_true',
                    help="rewrite the page's sections with test/mutation/equivalent.yaml")
    ap.add_argument('--venv', type=Path, default=VENV, help='default: .venv-mutation')
    args = ap.parse_args(argv)
    unknown = [m for m in args.modules if m not in MODULES]
    if unknown:
        ap.error(f'unknown module(s) {unknown}; known: {list(MODULES)}')
    names = args.modules or list(MODULES)
    if args.list:
        for name in names:
            print(f'{name}: {MODULES[name][0]} <- {" ".join(MODULES[name][1])}')
        return 0
    if args.render:
        write_page(read_page())
        return 0
    mutmut = ensure_venv(args.venv)
    python = args.venv / 'bin' / 'python'
    if Path(sys.prefix).resolve() != args.venv.resolve():   # the rest in that environment
        os.execv(str(python), [str(python), str(Path(__file__).resolve()), *sys.argv[1:]])
    results = []
    for name in names:
        r = run_module(name, mutmut, args.budget_s)
        results.append(r)
        print(f"{name}: {r['total']} mutants, {r['counts']}"
              f"{' (stopped at its budget)' if r['stopped'] else ''}", flush=True)
        write_page(results)
    return 0


if __name__ == '__main__':
    sys.exit(main())
