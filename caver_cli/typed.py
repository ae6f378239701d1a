"""Build typed dataclasses from plain YAML/JSON data, with errors that name the key and the file.

Used for the run configuration, scene files and the material library: every place where a user
writes a mapping that must become a typed object. Unknown keys and wrong types are errors.
"""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Mapping
from typing import Any, Literal, TypeVar, Union, get_args, get_origin, get_type_hints

from caver_cli.errors import ConfigError

T = TypeVar("T")


DEFAULT_REFERENCE = "configs/default.yaml"
"""Where a user sees every key of a config with its type and meaning (scenes and materials pass theirs)."""


def build(cls: type[T], data: Any, *, where: str, source: str, error: type[Exception] = ConfigError,
          partial_ok: bool = False, reference: str = DEFAULT_REFERENCE) -> T:
    """Turn ``data`` into an instance of dataclass ``cls``.

    ``where`` is the dotted key path shown in errors, ``source`` the file it came from. Keys the
    dataclass lacks are errors; missing keys are errors unless the field has a default.
    """
    if not isinstance(data, Mapping):
        raise error(f"{source}: '{where or 'top level'}' must be a mapping, got {_kind(data)}", _fix(reference))
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        key = f"{where}.{unknown[0]}" if where else str(unknown[0])
        raise error(f"{source}: unknown key '{key}'",
                    f"Valid keys under '{where or 'top level'}': {', '.join(sorted(fields))}")
    values = {}
    for name, field in fields.items():
        key = f"{where}.{name}" if where else name
        if name not in data:
            has_default = (field.default is not dataclasses.MISSING
                           or field.default_factory is not dataclasses.MISSING)
            if has_default or partial_ok:
                continue
            raise error(f"{source}: missing key '{key}'", f"Add it (see {reference})")
        values[name] = convert(hints[name], data[name], where=key, source=source, error=error, reference=reference)
    return cls(**values)


def convert(tp: Any, value: Any, *, where: str, source: str, error: type[Exception] = ConfigError,
            reference: str = DEFAULT_REFERENCE) -> Any:
    """Check and convert one value to type ``tp`` (the subset of typing the configs use)."""
    origin = get_origin(tp)
    args = get_args(tp)
    if tp is Any:
        return value
    if origin in (Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        problems = []
        for option in (a for a in args if a is not type(None)):
            try:
                return convert(option, value, where=where, source=source, error=error, reference=reference)
            except error as exc:  # try the next member of the union
                problems.append(str(exc))
        raise error(f"{source}: '{where}' has the wrong type: expected {_name(tp)}, "
                    f"got {_kind(value)} {value!r}", _fix(reference))
    if origin is Literal:
        if value not in args:
            raise error(f"{source}: '{where}' must be one of {', '.join(map(repr, args))}, "
                        f"got {value!r}", _fix(reference))
        return value
    if dataclasses.is_dataclass(tp):
        return build(tp, value, where=where, source=source, error=error, reference=reference)
    if origin in (list, tuple) or tp in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise error(f"{source}: '{where}' must be a list, got {_kind(value)} {value!r}", _fix(reference))
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise error(f"{source}: '{where}' must have {len(args)} items, got {len(value)}", _fix(reference))
            return tuple(convert(a, v, where=f"{where}[{i}]", source=source, error=error, reference=reference)
                         for i, (a, v) in enumerate(zip(args, value)))
        item = args[0] if args else Any
        items = [convert(item, v, where=f"{where}[{i}]", source=source, error=error, reference=reference)
                 for i, v in enumerate(value)]
        return tuple(items) if (origin is tuple or tp is tuple) else items
    if origin is dict or tp is dict:
        if not isinstance(value, Mapping):
            raise error(f"{source}: '{where}' must be a mapping, got {_kind(value)}", _fix(reference))
        vt = args[1] if args else Any
        return {str(k): convert(vt, v, where=f"{where}.{k}", source=source, error=error, reference=reference)
                for k, v in value.items()}
    if tp is bool:
        if not isinstance(value, bool):
            raise error(f"{source}: '{where}' must be true or false, got {value!r}", _fix(reference))
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise error(f"{source}: '{where}' must be an integer, got {_kind(value)} {value!r}", _fix(reference))
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise error(f"{source}: '{where}' must be a number, got {_kind(value)} {value!r}", _fix(reference))
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise error(f"{source}: '{where}' must be a string, got {_kind(value)} {value!r}", _fix(reference))
        return value
    raise TypeError(f"unsupported config type {tp!r} at {where}")  # a programming error


def _fix(reference: str) -> str:
    return f"Correct it (every key's type and meaning: {reference})"


def _kind(value: Any) -> str:
    return "null" if value is None else type(value).__name__


def _name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def to_plain(obj: Any) -> Any:
    """A dataclass tree as plain dicts/lists (JSON- and YAML-serialisable)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_plain(v) for k, v in obj.items()}
    return obj

