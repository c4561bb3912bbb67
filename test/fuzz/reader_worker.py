"""The worker of :mod:`isolated`: one JSON request per stdin line, one JSON answer per line."""
import json
import sys
import traceback


def handle(req):
    kind = req['kind']
    if kind == 'ping':
        from skate_ros.formats import read_session  # noqa: F401  (import cost paid once)
        return {'outcome': 'ok'}
    if kind == 'session':
        from skate_ros.formats import read_session
        session = read_session(req['path'])
        return {'outcome': 'ok', 'frames': len(session)}
    if kind == 'bag':
        from skate_ros.formats import BagReader
        reader = BagReader(req['path'])
        n = sum(1 for _ in reader.messages())
        return {'outcome': 'ok', 'messages': n, 'damage': reader.damage}
    if kind == 'repair':
        from skate_ros.formats.bag_repair import repair_bag
        report = repair_bag(req['path'], req['out'])
        return {'outcome': 'ok', 'messages': sum(report.messages.values())}
    raise ValueError(f'unknown request {kind!r}')


def main():
    from skate_ros.core.errors import SkateError
    for line in sys.stdin:
        req = json.loads(line)
        try:
            answer = handle(req)
        except SkateError as exc:
            answer = {'outcome': 'error', 'type': type(exc).__name__, 'message': str(exc)}
        except Exception as exc:  # what the fuzz tests look for
            answer = {'outcome': 'unexpected', 'type': type(exc).__name__,
                      'traceback': traceback.format_exc()}
        print(json.dumps(answer), flush=True)


if __name__ == '__main__':
    main()
