"""Typed errors a user can cause. The CLI turns each into one line and exit code 2."""

from __future__ import annotations


class CrowdsimError(Exception):
    """Base class of every error crowdsim raises on purpose."""


class UserError(CrowdsimError):
    """Bad input from the user (a file, a key, a value): reported as one line, exit code 2."""


class DataFormatError(UserError):
    """A dataset file that cannot be read: names ``file:line`` and the problem."""

    def __init__(self, path: str, line: int | None, problem: str) -> None:
        self.path = str(path)
        self.line = line
        self.problem = problem
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {problem}")


class CheckpointError(UserError):
    """A checkpoint of another version or shape, or not a crowdsim checkpoint at all."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, unwinding like Ctrl-C (the CLI raises it; a run names it in metrics.json)."""


def interrupt_behind(exc: BaseException) -> BaseException | None:
    """The Ctrl-C / SIGTERM that an ordinary exception stands for, if any.

    A signal whose Python handler runs while compiled code (a numba kernel) is on the stack
    reaches the caller as ``SystemError: ... returned a result with an exception set``, with the
    handler's KeyboardInterrupt as its cause. Code that catches ``Exception`` to keep going must
    re-raise that, or the user's Ctrl-C (or a scheduler's SIGTERM) is silently swallowed.

    >>> try:
    ...     raise SystemError("returned a result with an exception set") from KeyboardInterrupt()
    ... except SystemError as exc:
    ...     type(interrupt_behind(exc)).__name__
    'KeyboardInterrupt'
    >>> interrupt_behind(ValueError("plain")) is None
    True
    """
    seen: set[int] = set()
    link: BaseException | None = exc
    while link is not None and id(link) not in seen:
        if isinstance(link, KeyboardInterrupt):
            return link
        seen.add(id(link))
        link = link.__cause__ or link.__context__
    return None
