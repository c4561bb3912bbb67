"""skate-ros view: the board, its margins and the warning in Rerun, live or from a bag.

Without BAG it subscribes to the graph's topics on the current ROS_DOMAIN_ID (a process of its
own: the graph never waits for it); with BAG it plays the bag into the viewer on the bag's own
stamps. ``--web`` serves Rerun's web viewer (this machine only, unless ``--bind``), ``--save``
records what is shown to an .rrd file; with neither, Rerun's native viewer opens. The layout
is the project's blueprint (skate_ros/view/layout.py, docs/VIEW.md). Needs the extra 'view'
(``pip install '.[view]'``; ``./skate view`` installs it).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from skate_ros.core.errors import SkateError

HELP = 'see the board, speed against wobble speed and the warning in Rerun (live or a bag)'


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('bag', nargs='?', help='a bag directory or .mcap file to play into the '
                   'viewer (default: the live graph on this ROS_DOMAIN_ID)')
    p.add_argument('--web', action='store_true',
                   help='serve the web viewer and print its address (no display needed)')
    p.add_argument('--port', type=int, help='--web: HTTP port (default: config/view.yaml)')
    p.add_argument('--grpc-port', type=int,
                   help="--web: the port of the web viewer's stream (default: config/view.yaml)")
    p.add_argument('--bind', help='--web: address to listen on (default 127.0.0.1, this '
                   'machine only; 0.0.0.0 for a laptop or tablet on the lab network)')
    p.add_argument('--save', metavar='FILE.rrd', help='record what is shown to an .rrd file')
    p.add_argument('--somatosensory-weight', type=float,
                   help="the rider's W_s for the pole map (default: what the wobble monitor "
                   'reports in /diagnostics)')
    p.add_argument('--duration', type=float, metavar='S',
                   help='stop after S seconds (live; with BAG and --web: serve this long, '
                   'default until Ctrl-C)')


def _require_rerun() -> None:
    try:
        import rerun  # noqa: F401
    except ImportError:
        raise SkateError("the viewer needs Rerun: pip install '.[view]' (./skate view installs "
                         'it)') from None


def _settings(args) -> tuple[dict, object]:
    from skate_ros.core.board.drawing import BoardShape
    from skate_ros.core.params import load_ros_parameters
    from skate_ros.view.session import Outputs

    s = load_ros_parameters('view.yaml', 'view')
    drawn = load_ros_parameters('estimator_node.yaml')['board_markers']
    shape = BoardShape.from_config(drawn['wheel_length_m'], drawn['velocity_arrow_s'])
    for name in ('port', 'grpc_port'):
        value = getattr(args, name)
        if value is not None and not 1 <= value <= 65535:
            raise SkateError(f'--{name.replace("_", "-")} {value}: a port is 1-65535')
    if args.duration is not None and not args.duration > 0:
        raise SkateError('--duration must be positive')
    w_s = args.somatosensory_weight
    if w_s is not None and not 0.0 <= w_s <= 1.0:
        raise SkateError(f'--somatosensory-weight {w_s}: W_s is a weight in [0, 1]')
    save = Path(args.save) if args.save else None
    if save is not None and save.suffix != '.rrd':
        raise SkateError(f'--save {save}: the file must end in .rrd')
    out = Outputs(web=args.web, save=save, bind=args.bind or str(s['bind']),
                  port=args.port or int(s['web_port']),
                  grpc_port=args.grpc_port or int(s['grpc_port']),
                  memory_limit=str(s['server_memory_limit']))
    return {'settings': s, 'shape': shape, 'outputs': out}, out


def _rosatello():
    from skate_ros.core.params import load_ros_parameters
    from skate_ros.core.wobble.wobble import RosatelloParams

    monitor = load_ros_parameters('wobble_monitor.yaml')
    return RosatelloParams.from_config(monitor['rosatello_config']), \
        float(monitor['somatosensory_weight'])


def _finish(rec, out, url: str | None, duration: float | None, bag: bool) -> None:
    rec.flush(timeout_sec=60.0)
    if url is not None and bag:
        print(f'serving the web viewer at {url} '
              f'({"for %g s" % duration if duration else "Ctrl-C stops"})', flush=True)
        end = time.monotonic() + duration if duration else None
        try:
            while end is None or time.monotonic() < end:
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass
    rec.flush(timeout_sec=60.0)
    rec.disconnect()
    if out.save is not None:
        print(f'recording written to {out.save}', flush=True)


def run(args: argparse.Namespace) -> int:
    bag = Path(args.bag) if args.bag else None
    if bag is not None and not bag.exists():
        raise SkateError(f'bag {bag} does not exist')
    built, out = _settings(args)
    out.check()
    _require_rerun()
    # the picture yields the CPU to the graph beside it: a person's view may lag a frame,
    # the rider's warning must not (docs/VIEW.md)
    os.nice(int(built['settings']['nice']))
    from skate_ros.nodes.node_params import graph_topics
    from skate_ros.view import layout
    from skate_ros.view.feed import Feed
    from skate_ros.view.session import analytics_off, open_recording

    said = analytics_off()
    if said:
        print(said, file=sys.stderr)
    topics = graph_topics()
    base, default_w_s = _rosatello()
    if bag is not None:
        from skate_ros.view.bag import open_bag, play, recorded_weight, truth_row

        reader = open_bag(bag)
        missing = layout.missing_panes(topics, reader.topics)
        truth, truth_path = truth_row(bag)
        w_s = args.somatosensory_weight
        if w_s is None:
            w_s = recorded_weight(reader, topics['diagnostics'])
        if w_s is None:
            w_s = default_w_s
            print(f'{bag}: the wobble monitor\'s W_s is not recorded: the pole map uses '
                  f'{w_s:g} (config/wobble_monitor.yaml; --somatosensory-weight sets it)',
                  file=sys.stderr)
        rec, url = open_recording(out, layout.blueprint(missing), f'{bag.name}')
        feed = Feed(rec, topics, built['shape'], built['settings'], truth, base, w_s)
        feed.note_missing(missing)
        for pane, names in missing.items():
            print(f'{bag}: no {" or ".join(names)}: the pane "{layout.PANES[pane][0]}" '
                  'says so', file=sys.stderr)
        n = play(reader, feed)
        print(f'{bag}: {n} messages shown'
              + (f', truth from {truth_path.name}' if truth_path else ''), flush=True)
        _finish(rec, out, url, args.duration, bag=True)
        return 0
    from skate_ros.nodes.viewer import spin_live

    rec, url = open_recording(out, layout.blueprint(), 'live')
    if url is not None:
        print(f'serving the web viewer at {url} (Ctrl-C stops)', flush=True)
    feed = Feed(rec, topics, built['shape'], built['settings'], None, base,
                args.somatosensory_weight)
    spin_live(feed, args.duration, lambda: print(
        f'viewing the live graph on ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID", "0")}'
        + (f', recording to {out.save}' if out.save else ''), flush=True))
    _finish(rec, out, None, None, bag=False)
    return 0
