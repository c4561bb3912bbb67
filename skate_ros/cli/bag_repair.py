"""skate-ros bag-repair: a complete, indexed copy of what a crashed or damaged bag still holds."""
from __future__ import annotations

import argparse

from .jsonout import print_json

HELP = ('copy every readable chunk of a damaged or cut-short bag into a new, complete bag '
        '(summary, indexes, metadata.yaml), as ros2 bag reindex / mcap recover do')


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('bag', help='bag directory or .mcap file')
    p.add_argument('--out', help='new bag (default <bag>_repaired, or X.repaired.mcap for a '
                   '.mcap file)')
    p.add_argument('--json', action='store_true', help='print the report as JSON')


def run(args: argparse.Namespace) -> int:
    from ..formats.bag_repair import repair_bag
    report = repair_bag(args.bag, args.out)
    doc = report.to_json()
    if args.json:
        print_json(doc)
        return 0
    print(f"{doc['source']} -> {doc['out']}: {doc['message_count']} messages in "
          f"{doc['chunks']} chunks")
    for name, count in sorted(doc['messages'].items()):
        print(f'  {name:28s} {count:7d}')
    for line in doc['lost_chunks']:
        print(f'LOST: {line}')
    for line in doc['stopped']:
        print(f'END: {line} (everything before it was copied)')
    if doc['orphan_messages']:
        print(f"LOST: {doc['orphan_messages']} messages whose channel or schema record is gone")
    return 0
