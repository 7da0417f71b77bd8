"""The progress bar shared by ``crowdsim sweep`` and ``crowdsim bench``."""

from pathlib import Path

import pytest

from crowdsim.commands._progress import EpisodeProgress


def test_counts_failed_rows_and_says_when_resuming(capsys):
    progress = EpisodeProgress("sweep", Path("out"), quiet=True)
    with progress.running():
        progress.on_start(4, 2)
        for status in ("ok", "failed", "error"):
            progress.on_row({"status": status})
    assert progress.failed == 2
    assert "resuming out: 2 of 4 episodes already finished" in capsys.readouterr().err


def test_interrupt_says_how_to_resume_and_reraises(capsys):
    progress = EpisodeProgress("bench", Path("runs/x"), quiet=True)
    with pytest.raises(KeyboardInterrupt), progress.running():
        progress.on_start(3, 0)
        raise KeyboardInterrupt
    err = capsys.readouterr().err
    assert "interrupted; finished episodes are in runs/x; rerun the same command to resume" in err
    assert progress._bar is None  # closed


def test_other_errors_pass_through_without_the_resume_line(capsys):
    progress = EpisodeProgress("sweep", Path("out"), quiet=True)
    with pytest.raises(ValueError), progress.running():
        progress.on_start(1, 0)
        raise ValueError("boom")
    assert "interrupted" not in capsys.readouterr().err
