"""Where the ETH/UCY files are: ``--data DIR``, else ``CROWDSIM_DATA``, else the user cache."""

from __future__ import annotations

import os
from pathlib import Path

from crowdsim.errors import UserError

ENV_VAR = "CROWDSIM_DATA"


def user_cache_dir() -> Path:
    """The per-user cache folder that `crowdsim data fetch eth-ucy` fills."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "crowdsim" / "eth_ucy"


def resolve_data_dir(
    explicit: str | Path | None = None, *, must_exist: bool = True, source: str = "data_dir"
) -> Path:
    """Resolve the ETH/UCY folder (holding all_data/, train/, val/).

    ``source`` names where ``explicit`` came from in the error (the CLI passes ``"--data"``).
    """
    if explicit is not None:
        path, origin = Path(explicit), source
    elif os.environ.get(ENV_VAR):
        path, origin = Path(os.environ[ENV_VAR]), ENV_VAR
    else:
        path, origin = user_cache_dir(), "the user cache"
    path = path.expanduser()
    if must_exist and not (path / "all_data").is_dir():
        raise UserError(
            f"no ETH/UCY data at {path} (from {origin}): expected all_data/, train/, val/ "
            f"there; pass the folder, set {ENV_VAR}, or run 'crowdsim data fetch eth-ucy'"
        )
    return path
