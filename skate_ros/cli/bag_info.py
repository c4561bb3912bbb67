"""skate-ros bag-info: what a bag holds, and whether (and where) it is damaged."""
from __future__ import annotations

import argparse

from .jsonout import print_json

HELP = 'list the topics, types and message counts of a bag, and report any damage'


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('bag', help='bag directory or .mcap file')
    p.add_argument('--json', action='store_true', help='print as JSON')


def run(args: argparse.Namespace) -> int:
    from ..formats import BagReader
    reader = BagReader(args.bag)
    info = {'bag': str(args.bag), 'messages': reader.message_count, 'damage': reader.damage,
            'topics': {t.name: {'type': t.msg_type, 'count': t.message_count}
                       for t in reader.topics.values()}}
    if args.json:
        print_json(info)
    else:
        print(f"{info['bag']}: {info['messages']} messages")
        for name, t in sorted(info['topics'].items()):
            print(f"  {name:28s} {t['type']:36s} {t['count']:7d}")
        if reader.damage:
            print(f'DAMAGED: {reader.damage} (everything before it is readable; '
                  f'`skate-ros bag-repair {args.bag}` writes a complete copy)')
    return 1 if reader.damage else 0
