"""The episode progress bar that resumable commands (``sweep``, ``bench``) share."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


class EpisodeProgress:
    """A tqdm bar fed by a runner's ``on_start(total, done)`` / ``on_row(row)`` callbacks.

    It says when a run resumes, counts failed episodes in the bar's postfix and, on Ctrl-C,
    tells the user where the finished episodes are and how to resume.

    >>> progress = EpisodeProgress("sweep", Path("out"), quiet=True)
    >>> progress.on_start(3, 0)
    >>> progress.on_row({"status": "ok"}); progress.on_row({"status": "failed"})
    >>> progress.failed
    1
    >>> progress.close()
    """

    def __init__(self, desc: str, out: Path, *, quiet: bool) -> None:
        self.desc, self.out, self.quiet = desc, out, quiet
        self.failed = 0
        self._bar = None

    def on_start(self, total: int, done: int) -> None:
        from tqdm import tqdm

        if done:
            print(f"resuming {self.out}: {done} of {total} episodes already finished",
                  file=sys.stderr)  # fmt: skip
        self._bar = tqdm(total=total, initial=done, unit="episode", desc=self.desc,
                         disable=self.quiet, file=sys.stderr, dynamic_ncols=True)  # fmt: skip

    def on_row(self, row: dict) -> None:
        self.failed += row.get("status") != "ok"
        if self._bar is not None:
            self._bar.update(1)
            if self.failed:
                self._bar.set_postfix(failed=self.failed)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    @contextmanager
    def running(self) -> Iterator[EpisodeProgress]:
        """Close the bar however the run ends; on Ctrl-C say how to resume, then re-raise."""
        try:
            yield self
        except KeyboardInterrupt:
            self.close()
            print(f"interrupted; finished episodes are in {self.out}; rerun the same command "
                  "to resume", file=sys.stderr)  # fmt: skip
            raise
        finally:
            self.close()
