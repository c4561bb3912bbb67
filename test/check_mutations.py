"""Apply each mutation of docs/mutations/*.yaml in a temporary copy and check its test fails.

Usage (from the repository root, in the environment):

    python test/check_mutations.py            # every mutation
    python test/check_mutations.py --list     # the list, without running
    python test/check_mutations.py --render   # rewrite docs/TESTING.md's table

A mutation is ``{file, find, replace, why, test}``: ``find`` occurs exactly once in ``file``
(test/test_mutation_list.py checks that on every run of the suite), ``test`` is a pytest node
id that passes on the tree and must fail (exit 1: tests failed, not a collection error) with
``find`` replaced. Not collected by pytest (its name does not start with ``test_``).
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
MUTATIONS = ROOT / 'docs' / 'mutations'
TESTING = ROOT / 'docs' / 'TESTING.md'
KEYS = ('file', 'find', 'replace', 'why', 'test')
BEGIN, END = '<!-- mutations: begin -->', '<!-- mutations: end -->'


def load() -> list[dict]:
    """Every mutation, each with ``source`` (its yaml file); raises ValueError if malformed."""
    out = []
    for path in sorted(MUTATIONS.glob('*.yaml')):
        entries = yaml.safe_load(path.read_text(encoding='utf-8')) or []
        if not isinstance(entries, list):
            raise ValueError(f'{path}: not a list of mutations')
        for n, entry in enumerate(entries):
            if not isinstance(entry, dict) or set(entry) != set(KEYS):
                raise ValueError(f'{path}: entry {n} must have exactly the keys {KEYS}')
            out.append({**{k: str(entry[k]) for k in KEYS}, 'source': path.name})
    return out


def render(mutations: list[dict]) -> str:
    def cell(text: str) -> str:
        return text.replace('|', '\\|').replace('\n', ' ')

    lines = ['| file | mutation | why it matters | test that fails |', '|---|---|---|---|']
    for m in mutations:
        lines.append(f"| `{m['file']}` | `{cell(m['find'])}` -> `{cell(m['replace'])}` | "
                     f"{cell(m['why'])} | `{m['test']}` |")
    return '\n'.join(lines)


def testing_md_with(table: str) -> str:
    text = TESTING.read_text(encoding='utf-8')
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f'{head}{BEGIN}\n{table}\n{END}{tail}'


def _copy_tree(dest: Path) -> None:
    files = subprocess.run(['git', 'ls-files', '-co', '--exclude-standard'], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.splitlines()
    for rel in files:
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


def check(m: dict, work: Path) -> tuple[bool, str]:
    """Run ``m``'s test in ``work`` (a copy of the tree) with the mutation applied."""
    target = work / m['file']
    original = target.read_text(encoding='utf-8')
    if original.count(m['find']) != 1:
        return False, f"find text occurs {original.count(m['find'])} times"
    target.write_text(original.replace(m['find'], m['replace']), encoding='utf-8')
    try:
        # the copy first on the path: the environment's editable install points at ROOT
        env = {**os.environ, 'PYTHONPATH': str(work)}
        run = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-x', '-p', 'no:randomly',
                              m['test']], cwd=work, env=env, capture_output=True, text=True,
                             timeout=600)
    finally:
        target.write_text(original, encoding='utf-8')
    tail = run.stdout.strip().splitlines()[-1:] or ['']
    return run.returncode == 1, f'pytest exit {run.returncode}: {tail[0]}'


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--list', action='store_true', help='print the mutations and exit')
    ap.add_argument('--render', action='store_true', help="rewrite docs/TESTING.md's table")
    ap.add_argument('--only', help='only mutations whose yaml file name contains this')
    args = ap.parse_args(argv)
    mutations = [m for m in load() if not args.only or args.only in m['source']]
    if args.render:
        TESTING.write_text(testing_md_with(render(load())), encoding='utf-8')
        return 0
    if args.list:
        print(render(mutations))
        return 0
    survivors = 0
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        _copy_tree(work)
        probe = subprocess.run([sys.executable, '-c',
                                'import skate_ros; print(skate_ros.__file__)'], cwd=work, env={**os.environ, 'PYTHONPATH': str(work)},
                               capture_output=True, text=True)
        if not probe.stdout.startswith(str(work)):
            print(f'the copy is not the package imported: {probe.stdout}{probe.stderr}')
            return 2
        for m in mutations:
            caught, detail = check(m, work)
            survivors += not caught
            print(f"{'caught  ' if caught else 'SURVIVED'} {m['file']}: {m['find']!r} "
                  f"-> {m['replace']!r} [{m['test']}] ({detail})", flush=True)
    print(f'{len(mutations) - survivors} caught, {survivors} survived')
    return 1 if survivors else 0


if __name__ == '__main__':
    sys.exit(main())
