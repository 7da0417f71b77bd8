"""Name registries: the one list of names for planners, pedestrian models, flows, backends.

A :class:`Registry` maps names to factories, the way Gymnasium's ``register(id,
entry_point="package.module:Class")`` does: an entry is a callable or a ``"module:attr"``
string imported on first use, so listing the names imports nothing heavy.  Besides the
registered names, a registry accepts any ``"package.module:Factory"`` (an outside class
named in a scenario file), and, with an entry-point ``group``, the entry points that
installed packages declare there (``[project.entry-points."crowdsim.planners"]``).  The
scenario schema validates against these registries, so a name is added in one place.

Example:
    >>> reg = Registry("shape")
    >>> reg.register("unit", "fractions:Fraction")
    >>> reg.names(), "unit" in reg, "fractions:Fraction" in reg, "box" in reg
    (('unit',), True, True, False)
    >>> reg.make("unit", numerator=3, denominator=6)
    Fraction(1, 2)
    >>> reg.check("box")
    Traceback (most recent call last):
    ...
    ValueError: not a shape; allowed: unit or 'package.module:Factory'
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

from crowdsim.errors import UserError

Factory = Callable[..., Any]


def is_import_spec(name: str) -> bool:
    """Whether ``name`` reads ``package.module:attr``."""
    module, sep, attr = name.partition(":")
    return bool(sep and module and attr) and all(p.isidentifier() for p in module.split("."))


def import_spec(spec: str) -> Any:
    """The object ``package.module:attr`` names (ImportError / AttributeError if none)."""
    module, _, attr = spec.partition(":")
    obj: Any = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


class Registry:
    """Names -> factories of one kind (``kind`` names it in messages).

    Args:
        kind: what the names are, for messages ("planner", "robot backend", ...).
        group: an entry-point group whose entries count as registered names.
        plugins: modules imported before the first lookup (they register names at import),
            so a name means the same thing whatever was imported before.
    """

    def __init__(self, kind: str, group: str | None = None, plugins: tuple[str, ...] = ()) -> None:
        self.kind = kind
        self.group = group
        self.plugins = plugins
        self._entries: dict[str, Factory | str] = {}
        self._extras_loaded = False

    def register(self, name: str, factory: Factory | str | None = None) -> Any:
        """Register ``factory`` (a callable or ``"module:attr"``) under ``name``; without a
        factory, a decorator."""

        def add(f: Factory | str) -> Factory | str:
            self._entries[name] = f
            return f

        if factory is None:
            return add
        add(factory)
        return None

    def _load_extras(self) -> None:
        if self._extras_loaded:
            return
        self._extras_loaded = True
        for module in self.plugins:
            try:
                importlib.import_module(module)
            except ModuleNotFoundError as exc:  # that module is optional; its imports are not
                if exc.name != module:
                    raise
        if self.group:
            for ep in entry_points(group=self.group):
                self._entries.setdefault(ep.name, ep.value)

    def names(self) -> tuple[str, ...]:
        """The registered names, in registration order (entry points last)."""
        self._load_extras()
        return tuple(self._entries)

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and (name in self.names() or is_import_spec(name))

    def __iter__(self):  # noqa: ANN204
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.names())

    def allowed(self) -> str:
        """The names as a message lists them."""
        return f"{', '.join(self.names())} or 'package.module:Factory'"

    def check(self, name: str) -> str:
        """``name`` if it is known (or an import spec), else ValueError listing the names."""
        if name not in self:
            raise ValueError(f"not a {self.kind}; allowed: {self.allowed()}")
        return name

    def get(self, name: str) -> Factory:
        """The factory of ``name`` (imported if need be); UserError when there is none."""
        self._load_extras()
        entry = self._entries.get(name, name if is_import_spec(name) else None)
        if entry is None:
            raise UserError(f"unknown {self.kind} {name!r}; allowed: {self.allowed()}")
        if isinstance(entry, str):
            try:
                entry = import_spec(entry)
            except (ImportError, AttributeError) as exc:
                raise UserError(f"{self.kind} {name!r} cannot be imported: {exc}") from None
        return entry

    def make(self, name: str, **kwargs: Any) -> Any:
        """``get(name)(**kwargs)``; a TypeError (bad parameters) becomes a UserError."""
        factory = self.get(name)
        try:
            return factory(**kwargs)
        except TypeError as exc:
            raise UserError(f"{self.kind} {name!r}: bad parameters ({exc})") from None
