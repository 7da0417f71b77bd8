"""`crowdsim data fetch eth-ucy`: put the public ETH/UCY files into the user cache."""

from __future__ import annotations

import argparse
import sys

from crowdsim.data.fetch import fetch_eth_ucy
from crowdsim.data.location import user_cache_dir


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="data_command", metavar="ACTION", required=True)
    fetch = sub.add_parser("fetch", help="download a dataset into the user cache")
    fetch.add_argument("dataset", choices=["eth-ucy"], help="which dataset (only eth-ucy)")
    fetch.add_argument("--to", default=None, help="target folder (default: the user cache)")
    fetch.add_argument("--timeout", type=float, default=15.0, help="seconds per file")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    target = Path(args.to) if args.to else user_cache_dir()
    written = fetch_eth_ucy(target, timeout=args.timeout, progress=lambda r: print(f"  {r}"))
    print(f"ETH/UCY in {target} ({len(written)} files downloaded)", file=sys.stderr)
    return 0
