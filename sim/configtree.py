"""Generic tools over a tree of frozen dataclasses: dump, hash, diff and typed dotted overrides.

The run's config (``sim.config.RunConfig``) is such a tree. Its dump (``to_dict``) is what logs,
CSVs and checkpoints record; its hash (``config_hash``) is the identity of a result; an override
``planner.obstacle.eta_rep=100`` (``apply_overrides``) replaces one leaf, parsed to the leaf's type,
and an unknown key or a value of the wrong type raises ``ConfigError`` with a one-line message.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import tomllib
import types
import typing
from collections.abc import Iterable
from pathlib import Path

from planner.base import LATER_KEY

HASH_HEX = 16  # hex digits of the SHA-256 kept as a config's identity


class ConfigError(ValueError):
    """An override or config file that does not fit the config tree (one line)."""


def to_dict(cfg) -> dict:
    """The tree as plain JSON types (tuples become lists)."""
    return json.loads(json.dumps(dataclasses.asdict(cfg), default=str))


_LATER = LATER_KEY  # one marker for both packages (planner.base.later_field writes it too)


def later(default=dataclasses.MISSING, *, default_factory=dataclasses.MISSING, neutral=dataclasses.MISSING):
    """A field added after results were recorded under the tree's hash (``dataclasses.field``).

    At its default (or at ``neutral``, the value that means "as before", e.g. a section that
    ``resolve_config`` fills) it is left out of ``identity_dict``, so every earlier config hash,
    and every CSV that carries one, stands; at any other value it is part of the identity.
    """
    factory = default_factory is not dataclasses.MISSING
    kw = {"default_factory": default_factory} if factory else {"default": default}
    base = default_factory() if factory else default
    meta = {_LATER: (base, base if neutral is dataclasses.MISSING else neutral)}
    return dataclasses.field(metadata=meta, **kw)


def _plain(cfg) -> dict:
    out = {}
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        if _LATER in f.metadata and any(v == n for n in f.metadata[_LATER]):
            continue
        out[f.name] = _plain(v) if dataclasses.is_dataclass(v) else v
    return out


def identity_dict(cfg) -> dict:
    """``to_dict`` less every ``later`` field at its default or neutral value."""
    return json.loads(json.dumps(_plain(cfg), default=str))


def _no_signed_zero(v):
    if isinstance(v, dict):
        return {k: _no_signed_zero(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_no_signed_zero(x) for x in v]
    return 0.0 if isinstance(v, float) and v == 0.0 else v


def canonical_json(tree: dict) -> str:
    """Sorted, compact JSON; -0.0 reads as 0.0 (equal configs, equal hashes)."""
    return json.dumps(_no_signed_zero(tree), sort_keys=True, separators=(",", ":"), default=str)


def config_hash(tree: dict) -> str:
    """First ``HASH_HEX`` hex digits of the SHA-256 of the canonical JSON of ``tree``."""
    return hashlib.sha256(canonical_json(tree).encode()).hexdigest()[:HASH_HEX]


def flatten(tree: dict, prefix: str = "") -> dict[str, object]:
    """``{"a": {"b": 1}}`` -> ``{"a.b": 1}``."""
    out: dict[str, object] = {}
    for k, v in tree.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out |= flatten(v, key + ".")
        else:
            out[key] = v
    return out


def diff_keys(a: dict, b: dict) -> list[str]:
    """Dotted keys whose values differ between two dumps (present in one only counts)."""
    fa, fb = flatten(a), flatten(b)
    return sorted(k for k in fa.keys() | fb.keys() if fa.get(k, "<absent>") != fb.get(k, "<absent>"))


def _hints(cls) -> dict[str, object]:
    return typing.get_type_hints(cls)


def _parse_scalar(text: str, kind: type, key: str):
    if kind is bool:
        low = text.strip().lower()
        if low not in ("true", "false", "1", "0"):
            raise ConfigError(f"{key}: expected true or false, got {text!r}")
        return low in ("true", "1")
    try:
        return kind(text)
    except ValueError as e:
        raise ConfigError(f"{key}: expected {kind.__name__}, got {text!r}") from e


def parse_value(value, hint, key: str):
    """``value`` (a string from ``--set``, or a TOML value) converted to the type ``hint``."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (types.UnionType, typing.Union):
        if value is None or (isinstance(value, str) and value.lower() in ("none", "null")):
            if type(None) in args:
                return None
        errors = []
        for arg in (a for a in args if a is not type(None)):
            try:
                return parse_value(value, arg, key)
            except ConfigError as e:
                errors.append(str(e))
        raise ConfigError(errors[0] if errors else f"{key}: cannot parse {value!r}")
    if origin is tuple:
        items = value if isinstance(value, list | tuple) else [s for s in str(value).split(",") if s.strip()]
        inner = args[0] if args else str
        return tuple(parse_value(v, inner, key) for v in items)
    if hint in (int, float, str, bool):
        if isinstance(value, str):
            return _parse_scalar(value, hint, key)
        if hint is float and isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, hint) and not (hint is int and isinstance(value, bool)):
            return value
        raise ConfigError(f"{key}: expected {hint.__name__}, got {value!r}")
    raise ConfigError(f"{key}: cannot set a value of type {hint}; set its fields instead")


def _set(cfg, path: list[str], value, key: str):
    names = [f.name for f in dataclasses.fields(cfg)]
    head = path[0]
    if head not in names:
        where = key[: len(key) - len(".".join(path))].rstrip(".") or "the run config"
        raise ConfigError(f"unknown config key {key!r}: {where} has {', '.join(names)}")
    current = getattr(cfg, head)
    if len(path) > 1:
        if not dataclasses.is_dataclass(current):
            raise ConfigError(f"unknown config key {key!r}: {head} is not a section"
                              + (" (unset for this planner/vehicle)" if current is None else ""))
        return dataclasses.replace(cfg, **{head: _set(current, path[1:], value, key)})
    if dataclasses.is_dataclass(current):
        raise ConfigError(f"{key} is a section; set one of its fields, e.g. {key}."
                          f"{dataclasses.fields(current)[0].name}=...")
    parsed = parse_value(value, _hints(type(cfg))[head], key)
    try:
        return dataclasses.replace(cfg, **{head: parsed})
    except (TypeError, ValueError) as e:  # the dataclass's own validation
        raise ConfigError(f"{key}={value!r}: {str(e).splitlines()[0]}") from e


def apply_overrides(cfg, overrides: Iterable[tuple[str, object]]):
    """``cfg`` with each ``(dotted.key, value)`` applied in order; raises ``ConfigError``."""
    for key, value in overrides:
        cfg = _set(cfg, key.split("."), value, key)
    return cfg


def parse_set(items: Iterable[str]) -> list[tuple[str, str]]:
    """``["a.b=1", ...]`` (``--set`` arguments) -> ``[("a.b", "1"), ...]``."""
    out = []
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set expects KEY=VALUE (e.g. planner.obstacle.eta_rep=100), got {item!r}")
        out.append((key.strip(), value.strip()))
    return out


def read_toml(path: Path) -> list[tuple[str, object]]:
    """A TOML config file as dotted overrides (its tables are the tree's sections)."""
    try:
        tree = tomllib.loads(Path(path).read_text())
    except FileNotFoundError as e:
        raise ConfigError(f"config file {path} not found") from e
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"config file {path}: {e}") from e
    return list(flatten(tree).items())
