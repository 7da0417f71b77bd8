"""`crowdsim stats DIR/compare.json [--reference NAME]`: the intervals and paired tests of a
finished ``crowdsim compare``, recomputed from its episodes without running any again.

It prints what compare.md holds under its main table (crowdsim.commands.compare: Wilson,
exact Poisson and bootstrap intervals; the exact McNemar test of each planner against the
reference on the same seeds, with the unpaired Fisher test beside it), so that the tests of
docs/reproduction.md come from the shipped compare.json files with one command each.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from crowdsim.errors import UserError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("compare_json", help="a compare.json written by crowdsim compare --out")
    parser.add_argument(
        "--reference",
        default=None,
        help="planner the others are tested against (default: the first in the file)",
    )


def load_episodes(path: Path) -> dict[str, list[dict[str, Any]]]:
    """``{planner: [episode metrics, ...]}`` of a compare.json, in its planner order."""
    try:
        data = json.loads(path.read_text())
        episodes = data["episodes"]
        if not isinstance(episodes, dict) or not episodes:
            raise TypeError
        for eps in episodes.values():
            for ep in eps:
                ep["robots"].values()  # noqa: B018 - checks the shape
    except OSError as exc:
        raise UserError(f"{path}: cannot read ({exc.strerror})") from None
    except (json.JSONDecodeError, KeyError, TypeError, AttributeError):
        raise UserError(f"{path}: not a compare.json (expected 'episodes': "
                        "{planner: [{'robots': {...}}, ...]})") from None  # fmt: skip
    return episodes


def run(args: argparse.Namespace) -> int:
    from crowdsim.commands.compare import interval_table, paired_table, paired_tests, summarise

    path = Path(args.compare_json)
    results = load_episodes(path)
    try:
        summaries = [{"planner": k, **summarise(v)} for k, v in results.items()]
    except (KeyError, TypeError, ZeroDivisionError):
        raise UserError(f"{path}: an episode lacks the robot metrics compare writes") from None
    tests = paired_tests(results, args.reference)
    print(f"{path}: {', '.join(f'{k} ({len(v)} episodes)' for k, v in results.items())}")
    print()
    print("95% intervals over robot episodes (crowdsim.stats):")
    print()
    print(interval_table(summaries))
    if tests:
        print()
        print(f"Paired on the same seeds against {tests[0]['reference']}:")
        print()
        print(paired_table(tests))
    return 0
