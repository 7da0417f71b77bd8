"""Download the public ETH/UCY files (Social-GAN split) into the user cache.

The files are the redistribution in the public StanfordASL/Trajectron-plus-plus repository
(experiments/pedestrians/raw/raw). Offline machines get a clear message after a timeout,
never a hang; files already present are kept (nothing the user has is overwritten).
"""

from __future__ import annotations

import urllib.error
import urllib.request
from collections.abc import Callable
from pathlib import Path

from crowdsim.data.scenes import RECORDINGS
from crowdsim.errors import UserError

BASE_URL = (
    "https://raw.githubusercontent.com/StanfordASL/Trajectron-plus-plus/master/"
    "experiments/pedestrians/raw/raw"
)


def expected_files() -> list[str]:
    """Relative paths of every file of the collection."""
    names = []
    for r in RECORDINGS:
        names += [f"all_data/{r.value}.txt", f"train/{r.value}_train.txt", f"val/{r.value}_val.txt"]
    return names


def fetch_eth_ucy(
    target: Path,
    timeout: float = 15.0,
    base_url: str = BASE_URL,
    progress: Callable[[str], None] | None = None,
) -> list[Path]:
    """Download missing files into ``target``; return the paths written."""
    written: list[Path] = []
    for rel in expected_files():
        dest = target / rel
        if dest.exists():
            continue
        dest.parent.mkdir(parents=True, exist_ok=True)
        url = f"{base_url}/{rel}"
        try:
            with urllib.request.urlopen(url, timeout=timeout) as response:  # noqa: S310
                payload = response.read()
        except (urllib.error.URLError, TimeoutError, OSError) as exc:
            raise UserError(
                f"cannot download {url} ({exc}); offline? copy the ETH/UCY files into "
                f"{target} or point CROWDSIM_DATA at them"
            ) from None
        tmp = dest.with_suffix(".part")
        tmp.write_bytes(payload)
        tmp.replace(dest)
        written.append(dest)
        if progress:
            progress(rel)
    return written
