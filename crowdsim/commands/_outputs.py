"""Checks shared by subcommands that write files the user names."""

from __future__ import annotations

from pathlib import Path

from crowdsim.errors import UserError


def check_output_file(path: Path | None, force: bool, flag: str) -> None:
    """Refuse to overwrite an existing file without --force, or to write into a missing folder."""
    if path is None:
        return
    if path.is_dir():
        raise UserError(f"{flag} {path}: is a folder; expected a file name")
    if path.exists() and not force:
        raise UserError(f"{flag} {path}: file exists (pass --force to overwrite)")
    if not path.parent.exists():
        raise UserError(f"{flag} {path}: folder {path.parent} does not exist")
    if not path.parent.is_dir():
        raise UserError(f"{flag} {path}: {path.parent} is a file, not a folder")
