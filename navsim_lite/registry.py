"""Finding agents and configuring them.

An agent is named in one of three ways:

- a built-in name (``constant_velocity``, ``human``, ...), see `BUILTIN_AGENTS`;
- the name of an entry point in the group ``navsim_lite.agents`` of an installed package, e.g. in its
  pyproject: ``[project.entry-points."navsim_lite.agents"] my_agent = "my_agent.agent:MyAgent"``;
- a reference ``package.module:ClassName``.

Classes are imported only when an agent is built, so listing agents imports neither torch nor casadi.
Configuration is the agent's `AgentConfig` dataclass; ``--set key=value`` overrides a field, parsed to the
field's declared type.
"""

from __future__ import annotations

import dataclasses
import importlib
import types
import typing
from dataclasses import dataclass
from enum import Enum
from importlib import metadata
from pathlib import Path
from typing import Any

from navsim_lite.agent import Agent, AgentConfig
from navsim_lite.errors import InputError

ENTRY_POINT_GROUP = "navsim_lite.agents"

BUILTIN_AGENTS: dict[str, str] = {
    "constant_velocity": "navsim_lite.agents.constant_velocity.agent:ConstantVelocityAgent",
    "diffe2e": "navsim_lite.agents.diffe2e.agent:DiffE2EAgent",
    "diffusiondrive": "navsim_lite.agents.diffusiondrive.agent:DiffusionDriveAgent",
    "ego_status_mlp": "navsim_lite.agents.ego_status_mlp.agent:EgoStatusMLPAgent",
    "human": "navsim_lite.agents.human.agent:HumanAgent",
    "pdm_closed": "navsim_lite.agents.pdm_closed.agent:PDMClosedAgent",
    "pdm_closed_mpc": "navsim_lite.agents.pdm_closed.agent:PDMClosedMPCAgent",
    "transfuser": "navsim_lite.agents.transfuser.agent:TransfuserAgent",
}


@dataclass(frozen=True)
class AgentEntry:
    name: str
    reference: str  # package.module:ClassName
    origin: str  # "built-in" or the distribution that declares the entry point


def available_agents() -> dict[str, AgentEntry]:
    """Every agent that can be named: built-ins first, then installed entry points (which cannot shadow a
    built-in: a clash keeps the built-in, so a stray package cannot silently replace a baseline)."""
    entries = {name: AgentEntry(name, ref, "built-in") for name, ref in BUILTIN_AGENTS.items()}
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name not in entries:
            dist = ep.dist.name if ep.dist is not None else "installed package"
            entries[ep.name] = AgentEntry(ep.name, ep.value, dist)
    return entries


def describe_agents() -> str:
    lines = [f"  {e.name:<20} {e.reference}  ({e.origin})" for e in available_agents().values()]
    return "available agents:\n" + "\n".join(lines)


def resolve_agent_class(name_or_ref: str) -> type[Agent]:
    """The class of a built-in, an entry point or a ``package.module:ClassName`` reference."""
    entries = available_agents()
    if name_or_ref in entries:
        reference = entries[name_or_ref].reference
    elif ":" in name_or_ref:
        reference = name_or_ref
    else:
        raise InputError(
            f"--agent {name_or_ref!r}: unknown agent; available: {', '.join(entries)} "
            "(or package.module:ClassName; `navsim-lite agents` shows where each comes from)"
        )
    module_name, _, attribute = reference.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise InputError(f"--agent {name_or_ref!r}: cannot import module {module_name!r}: {error}") from None
    cls: Any = module
    for part in attribute.split("."):
        cls = getattr(cls, part, None)
        if cls is None:
            raise InputError(
                f"--agent {name_or_ref!r}: module {module_name!r} has no attribute {attribute!r}"
            )
    if not (isinstance(cls, type) and issubclass(cls, Agent)):
        raise InputError(f"--agent {name_or_ref!r}: {reference} is not a subclass of navsim_lite.agent.Agent")
    return cls


# --- configuration --------------------------------------------------------------------------------------
_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


def parse_overrides(pairs: typing.Iterable[str]) -> tuple[tuple[str, str], ...]:
    """``["lr=1e-3", ...]`` -> ``(("lr", "1e-3"), ...)``; raises on an item without ``=``."""
    parsed = []
    for item in pairs:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise InputError(f"--set {item!r}: expected key=value")
        parsed.append((key.strip(), value.strip()))
    return tuple(parsed)


def apply_overrides(config: AgentConfig, overrides: typing.Iterable[tuple[str, str]]) -> AgentConfig:
    """A copy of ``config`` with each ``(key, text)`` parsed to the field's type; nested dataclass fields
    are reached with dots (``encoder.width=64``)."""
    for key, text in overrides:
        config = _override(config, key.split("."), text, key)
    return config


def _override(config: Any, path: list[str], text: str, full_key: str) -> Any:
    fields = {f.name: f for f in dataclasses.fields(config)}
    name = path[0]
    if name not in fields:
        known = ", ".join(fields) or "none"
        raise InputError(f"--set {full_key}: {type(config).__name__} has no field {name!r} (fields: {known})")
    hint = typing.get_type_hints(type(config))[name]
    current = getattr(config, name)
    if len(path) > 1:
        if not dataclasses.is_dataclass(current):
            raise InputError(f"--set {full_key}: field {name!r} is not a nested configuration")
        value = _override(current, path[1:], text, full_key)
    else:
        try:
            value = parse_value(hint, text)
        except (ValueError, TypeError) as error:
            raise InputError(f"--set {full_key}={text}: {error}") from None
    return dataclasses.replace(config, **{name: value})


def parse_value(hint: Any, text: str) -> Any:
    """Parse ``text`` as type ``hint``: bool, int, float, str, Path, Enum, ``X | None``, tuple/list of X."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        if type(None) in args and text.lower() in {"none", "null", ""}:
            return None
        errors = []
        for candidate in inner:
            try:
                return parse_value(candidate, text)
            except (ValueError, TypeError) as error:
                errors.append(str(error))
        raise ValueError("; ".join(errors))
    if origin in (tuple, list):
        items = [t.strip() for t in text.split(",") if t.strip()]
        item_type = args[0] if args else str
        values = [parse_value(item_type, t) for t in items]
        return tuple(values) if origin is tuple else values
    if origin is typing.Literal:
        if text not in [str(a) for a in args]:
            raise ValueError(f"expected one of {', '.join(map(str, args))}")
        return next(a for a in args if str(a) == text)
    if hint is bool:
        if text.lower() in _TRUE:
            return True
        if text.lower() in _FALSE:
            return False
        raise ValueError(f"expected a boolean (true/false), got {text!r}")
    if hint is int:
        try:
            return int(text)
        except ValueError:
            raise ValueError(f"expected an integer, got {text!r}") from None
    if hint is float:
        try:
            return float(text)
        except ValueError:
            raise ValueError(f"expected a number, got {text!r}") from None
    if hint is str:
        return text
    if hint is Path:
        return Path(text)
    if isinstance(hint, type) and issubclass(hint, Enum):
        try:
            return hint[text.upper()]
        except KeyError:
            raise ValueError(f"expected one of {', '.join(m.name.lower() for m in hint)}") from None
    raise TypeError(f"fields of type {hint!r} cannot be set from the command line")


def config_to_dict(config: AgentConfig) -> dict[str, Any]:
    """JSON-able view of a configuration (for summary.json)."""

    def plain(value):
        if dataclasses.is_dataclass(value):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, Enum):
            return value.name.lower()
        if isinstance(value, (tuple, list)):
            return [plain(v) for v in value]
        if isinstance(value, Path):
            return str(value)
        return value

    return plain(config)


@dataclass(frozen=True)
class AgentSpec:
    """Everything needed to build the same agent in another process: picklable, so workers (local or
    Ray) rebuild the agent themselves instead of receiving a pickled model."""

    agent: str  # name or package.module:ClassName
    overrides: tuple[tuple[str, str], ...] = ()
    checkpoint: Path | None = None
    feature_cache: Path | None = None  # read features from this feature cache (results are the same)

    def agent_class(self) -> type[Agent]:
        return resolve_agent_class(self.agent)

    def config(self) -> AgentConfig:
        cls = self.agent_class()
        return apply_overrides(cls.config_class(), self.overrides)

    def build(self, initialize: bool = True) -> Agent:
        cls = self.agent_class()
        agent = cls(self.config())
        if initialize:
            agent.initialize(Path(self.checkpoint) if self.checkpoint is not None else None)
        if self.feature_cache is not None:
            from navsim_lite.training.feature_cache import FeatureCache

            agent.feature_cache = FeatureCache(self.feature_cache)
        return agent


__all__ = [
    "BUILTIN_AGENTS",
    "ENTRY_POINT_GROUP",
    "AgentEntry",
    "AgentSpec",
    "apply_overrides",
    "available_agents",
    "config_to_dict",
    "describe_agents",
    "parse_overrides",
    "parse_value",
    "resolve_agent_class",
]
