"""Where the viewer's recording goes: Rerun's native viewer, its web viewer, an .rrd file.

Rerun's usage analytics are switched off before anything starts (riders' sessions stay in the
lab): the viewer reads them from Rerun's own setting, ``rerun analytics disable``, which is set
here if it is not yet, and ``FORCE_RERUN_ANALYTICS`` (which would force them on) is removed from
this process's environment, so also from the native viewer it spawns; the web viewer's address
carries ``analytics=off``.
"""
from __future__ import annotations

import errno
import os
import socket
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

from skate_ros.core.errors import SkateError

APPLICATION_ID = 'skate_ros'


def analytics_off() -> str | None:
    """Rerun's analytics off for this user; what was done, for the console (None: already)."""
    os.environ.pop('FORCE_RERUN_ANALYTICS', None)
    import rerun_bindings

    if not rerun_bindings.analytics_allowed():
        return None
    done = subprocess.run([sys.executable, '-m', 'rerun', 'analytics', 'disable'],
                          capture_output=True, text=True, timeout=60)
    if done.returncode != 0:
        raise SkateError('could not switch off Rerun\'s usage analytics (`rerun analytics '
                         f'disable` said: {(done.stderr or done.stdout).strip()[:200]}); run it '
                         'by hand, then start the viewer again')
    return ("Rerun's usage analytics switched off for this user (rerun analytics disable; "
            "`rerun analytics enable` turns them on)")


def has_display() -> bool:
    return bool(os.environ.get('DISPLAY') or os.environ.get('WAYLAND_DISPLAY'))


def check_port(bind: str, port: int, what: str) -> None:
    """Raise SkateError naming ``port`` if it cannot be bound on ``bind``."""
    family = socket.AF_INET6 if ':' in bind else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        try:
            s.bind((bind, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise SkateError(f'port {port} ({what}) is in use on {bind}: another viewer or '
                                 'server holds it; choose a free one with --port '
                                 '(or --grpc-port)') from None
            raise SkateError(f'cannot listen on {bind} port {port} ({what}): {exc.strerror}'
                             ) from None


@dataclass
class Outputs:
    """What the user asked for: ``web`` (serve the web viewer on ``bind``:``port``, its stream
    on ``grpc_port``), ``save`` (an .rrd file), the native viewer otherwise."""

    web: bool
    save: Path | None
    bind: str
    port: int
    grpc_port: int
    memory_limit: str

    def check(self) -> None:
        if not self.web and self.save is None and not has_display():
            raise SkateError('no display for the native viewer: use --web (a browser) or '
                             '--save FILE.rrd')
        if self.web:
            check_port(self.bind, self.port, 'web viewer')
            check_port(self.bind, self.grpc_port, "the web viewer's stream")
        if self.save is not None and not self.save.parent.is_dir():
            raise SkateError(f'--save {self.save}: no directory {self.save.parent}')


def page_url(bind: str, port: int, grpc_uri: str) -> str:
    """The address a browser opens (this machine's name when serving the lab's network)."""
    host = socket.getfqdn() if bind in ('0.0.0.0', '::') else bind
    if bind in ('0.0.0.0', '::'):
        grpc_uri = grpc_uri.replace('0.0.0.0', host).replace('[::]', host)
    return f'http://{host}:{port}/?url={quote(grpc_uri, safe="")}&analytics=off'


def open_recording(out: Outputs, blueprint, recording_name: str):
    """A RecordingStream with its sinks set; (stream, the web page's URL or None)."""
    import rerun as rr

    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_name)
    sinks = []
    url = None
    if out.web:
        relay = rr.RelayServerSink(out.bind, out.grpc_port, server_memory_limit=out.memory_limit,
                                   cors_allow_origin=[f'http://*:{out.port}'])
        sinks.append(relay)
        try:
            rr.serve_web_viewer(bind_ip=out.bind, web_port=out.port, open_browser=False,
                                connect_to=relay.uri)
        except Exception as exc:   # e.g. the port taken between the check and now
            raise SkateError(f'cannot serve the web viewer on {out.bind} port {out.port}: '
                             f'{exc}') from None
        url = page_url(out.bind, out.port, relay.uri)
    elif out.save is None:
        rr.spawn(connect=False, hide_welcome_screen=True)
        sinks.append(rr.GrpcSink())
    if out.save is not None:
        sinks.append(rr.FileSink(str(out.save)))
    rec.set_sinks(*sinks, default_blueprint=blueprint)
    rec.send_recording_name(recording_name)
    return rec, url
