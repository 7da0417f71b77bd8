"""Key paths of raw scenario data: overrides, YAML line numbers, one-line error messages.

The helpers behind :func:`crowdsim.scenario.load_scenario`'s errors (file, line, key path,
value, what is allowed) and its ``key.path=value`` overrides.

Example:
    >>> data = {"robots": [{"planner": {"name": "cvae"}}]}
    >>> apply_override(data, "robots.0.planner={name: straight}")
    >>> data["robots"][0]["planner"], format_loc(split_key("robots.0.planner.name"))
    ({'name': 'straight'}, 'robots[0].planner.name')
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

import yaml
from pydantic import BaseModel

from crowdsim.errors import UserError


def split_key(key: str) -> list[str | int]:
    """``robots.0.planner.name`` or ``robots[0].planner`` -> ["robots", 0, "planner", ...]."""
    parts: list[str | int] = []
    for token in re.split(r"\.(?![^\[]*\])", key):
        for m in re.finditer(r"([^\[\]]+)|\[(\d+)\]", token):
            name, index = m.group(1), m.group(2)
            if index is not None:
                parts.append(int(index))
            elif name.isdigit():
                parts.append(int(name))
            else:
                parts.append(name)
    if not parts:
        raise UserError(f"override {key!r}: empty key path")
    return parts


def apply_override(data: dict, override: str) -> None:
    """Apply one ``key.path=value`` override (value parsed as YAML) to raw scenario data."""
    if "=" not in override:
        raise UserError(f"override {override!r}: expected key.path=value (e.g. duration=10)")
    key, raw = override.split("=", 1)
    try:
        value = yaml.safe_load(raw) if raw.strip() else None
    except yaml.YAMLError as exc:
        line = str(exc).splitlines()[0]
        raise UserError(f"override {override!r}: value is not valid YAML ({line})") from None
    parts = split_key(key.strip())
    node: Any = data
    for depth, part in enumerate(parts[:-1]):
        nxt = parts[depth + 1]
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                size = len(node) if isinstance(node, list) else 0
                raise UserError(
                    f"override {override!r}: {format_loc(parts[: depth + 1])} does not exist "
                    f"(list of {size})"
                )
            node = node[part]
        else:
            if not isinstance(node, dict):
                raise UserError(
                    f"override {override!r}: {format_loc(parts[:depth])} is not a mapping"
                )
            if node.get(part) is None:
                node[part] = [] if isinstance(nxt, int) else {}
            node = node[part]
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last > len(node):
            raise UserError(f"override {override!r}: {format_loc(parts)} does not exist")
        if last == len(node):
            node.append(value)
        else:
            node[last] = value
    else:
        if not isinstance(node, dict):
            raise UserError(f"override {override!r}: {format_loc(parts[:-1])} is not a mapping")
        node[last] = value


def format_loc(loc: Sequence[str | int]) -> str:
    """A key path as written in messages: ``robots[0].planner.name``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def yaml_line(root: yaml.Node | None, loc: Sequence[str | int]) -> int | None:
    """1-based line of the deepest YAML node along ``loc`` that exists."""
    if root is None:
        return None
    node, line = root, root.start_mark.line + 1
    for part in loc:
        if isinstance(node, yaml.MappingNode) and isinstance(part, str):
            for k, v in node.value:
                if getattr(k, "value", None) == part:
                    node, line = v, k.start_mark.line + 1
                    break
            else:
                return line
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
            if part >= len(node.value):
                return line
            node = node.value[part]
            line = node.start_mark.line + 1
        else:
            return line
    return line


def allowed_keys(schema: type[BaseModel], loc: Sequence[str | int]) -> list[str]:
    """Keys allowed in the mapping that holds ``loc[-1]`` (walks the schema)."""
    model: Any = schema
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        fields = getattr(model, "model_fields", {})
        if part not in fields:
            return []
        model = inner_model(fields[part].annotation)
        if model is None:
            return []
    if isinstance(model, tuple):  # a discriminated union: offer the union of keys
        keys: list[str] = []
        for m in model:
            keys += [k for k in m.model_fields if k not in keys]
        return keys
    return [k for k in getattr(model, "model_fields", {}) if k != "base_dir"]


def inner_model(annotation: Any) -> Any:
    """The pydantic model(s) inside a field annotation (a tuple for a union), or None."""
    import typing

    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    args = typing.get_args(annotation)
    models = []
    for arg in args:
        inner = inner_model(arg)
        if isinstance(inner, tuple):
            models += list(inner)
        elif inner is not None:
            models.append(inner)
    if len(models) == 1:
        return models[0]
    return tuple(models) if models else None


def short_repr(value: Any) -> str:
    """repr cut to 60 characters."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def key_place(
    where: str, root: yaml.Node | None, loc: Sequence[str | int], overrides: Sequence[str]
) -> str:
    """``file:line`` of a key, or ``file (override k=v)`` when an override set it."""
    for ov in overrides:
        key = split_key(ov.split("=", 1)[0].strip())
        if list(loc[: len(key)]) == key or list(key[: len(loc)]) == list(loc):
            return f"{where} (override {ov})"
    line = yaml_line(root, loc)
    return f"{where}:{line}" if line else where


def format_error(
    schema: type[BaseModel],
    where: str,
    root: yaml.Node | None,
    err: dict,
    overrides: Sequence[str] = (),
) -> str:
    """One line for one pydantic error of ``schema``: place (file:line or the override), key
    path, the value and what is allowed."""
    loc = [p for p in err["loc"] if not (isinstance(p, str) and p in UNION_TAGS)]
    place = key_place(where, root, loc, overrides)
    key = format_loc(loc)
    etype = err["type"]
    if etype == "extra_forbidden":
        allowed = allowed_keys(schema, loc)
        return f"{place}: {key}: unknown key; allowed keys here: {', '.join(allowed)}"
    if etype == "missing":
        return f"{place}: {key}: missing required key"
    msg = err["msg"]
    msg = msg.removeprefix("Value error, ")
    if etype == "union_tag_invalid":
        return f"{place}: {key}.kind: got {short_repr(err['input'].get('kind'))}; {msg}"
    value = err.get("input")
    if isinstance(value, dict) and etype == "value_error":
        return f"{place}: {key}: {msg}"
    return f"{place}: {key}: got {short_repr(value)}; {msg}"


# pydantic's union-member tags, dropped from key paths
UNION_TAGS = {"wall", "polygon", "box", "str", "int", "literal['auto','random']", "none"}


def duplicate_key(node: yaml.Node | None) -> tuple[str, int] | None:
    """The first key repeated inside one YAML mapping (``safe_load`` keeps the last silently).

    >>> duplicate_key(yaml.compose("a: 1\\nb: {c: 1, c: 2}\\n", Loader=yaml.SafeLoader))
    ('c', 2)
    """
    if isinstance(node, yaml.MappingNode):
        seen: set[str] = set()
        for key, value in node.value:
            if isinstance(key, yaml.ScalarNode):
                if key.value in seen:
                    return key.value, key.start_mark.line + 1
                seen.add(key.value)
            found = duplicate_key(value)
            if found is not None:
                return found
    elif isinstance(node, yaml.SequenceNode):
        for item in node.value:
            found = duplicate_key(item)
            if found is not None:
                return found
    return None
