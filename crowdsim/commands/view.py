"""`crowdsim view DIR`: re-open a finished run's browser playback.

Opens ``DIR/playback.html`` in the default browser (it is self-contained and works from
file://), or with ``--serve`` serves DIR on http://127.0.0.1 until Ctrl-C (for a browser on
another machine through an SSH tunnel). A run folder with ``episode.npz`` but no playback yet
gets one written first (nothing existing is overwritten). ``--no-open`` only prints the address.
"""

from __future__ import annotations

import argparse
import functools
import http.server
import webbrowser
from pathlib import Path

from crowdsim.errors import UserError

PLAYBACK = "playback.html"
EPISODE = "episode.npz"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", type=Path, metavar="DIR", help="a run's output folder")
    parser.add_argument(
        "--serve", action="store_true", help="serve DIR over http on localhost instead of file://"
    )
    parser.add_argument("--port", type=int, default=0, help="port for --serve (0: any free one)")
    parser.add_argument("--no-open", action="store_true", help="do not start a browser")


def find_playback(directory: Path) -> Path:
    """DIR's playback.html, written from DIR/episode.npz if only the episode is there."""
    directory = Path(directory)
    if directory.is_file() and directory.suffix == ".html":
        return directory
    if not directory.is_dir():
        raise UserError(f"{directory}: no such run folder")
    playback = directory / PLAYBACK
    if playback.is_file():
        return playback
    episode = directory / EPISODE
    if not episode.is_file():
        raise UserError(f"{directory}: has no {PLAYBACK} (nor {EPISODE} to make one from)")
    from crowdsim.recording import EpisodeRecord
    from crowdsim.render import write_playback

    try:
        record = EpisodeRecord.load(episode)
    except (OSError, KeyError, ValueError) as exc:
        raise UserError(f"{episode}: not a readable episode record ({exc})") from exc
    return write_playback(record, playback)


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:  # noqa: A002 - stdlib name
        pass


def make_server(directory: Path, port: int = 0) -> http.server.ThreadingHTTPServer:
    """An http server on 127.0.0.1 serving ``directory`` (port 0: the OS picks one)."""
    handler = functools.partial(_QuietHandler, directory=str(directory))
    return http.server.ThreadingHTTPServer(("127.0.0.1", port), handler)


def run(args: argparse.Namespace) -> int:
    existed = (Path(args.dir) / PLAYBACK).is_file() or Path(args.dir).is_file()
    playback = find_playback(args.dir)
    if not existed:
        print(f"wrote {playback} (from {playback.parent / EPISODE})")
    if not args.serve:
        url = playback.resolve().as_uri()
        opened = False if args.no_open else webbrowser.open(url, new=2)
        print(f"{'opened' if opened else 'open'} {url}")
        return 0
    try:
        server = make_server(playback.parent, args.port)
    except OSError as exc:
        raise UserError(f"--port {args.port}: cannot listen on 127.0.0.1 ({exc.strerror})") from exc
    url = f"http://127.0.0.1:{server.server_address[1]}/{playback.name}"
    print(f"serving {url} (Ctrl-C to stop)")
    if not args.no_open:
        webbrowser.open(url, new=2)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    return 0
