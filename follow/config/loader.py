"""Loading a YAML config with ``--set key=value`` overrides into an ``AppConfig``.

Rules (docs/control.md repeats them for users):

- ``load_config(None)`` loads ``configs/sim.yaml`` of this checkout (or of the installed
  package's data files, ``follow.core.data_files``), or the built-in
  defaults (which fly the sim) where that file is missing.
- An override is ``dotted.key=value``; the value is parsed as YAML (``3``, ``true``,
  ``null``, ``[a, b]``, ``"text"``) and replaces that key.
- Relative paths in the file resolve against the file's folder; relative paths given by an
  override resolve against the current directory.
- An override that changes a section's ``type`` (``tracker.type=oracle``, ``source.type=
  opencv``) starts that section afresh: the file's keys of the other kind are dropped, so
  later overrides fill in the new kind.
- Every problem becomes a ``ConfigError`` naming the origin (file and YAML line, or
  ``--set``), the dotted field and the reason.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, NoReturn, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from follow.config.app import AppConfig
from follow.config.errors import ConfigError, ConfigIssue
from follow.core.data_files import data_root

__all__ = [
    "DEFAULT_CONFIG_PATH",
    "REPO_ROOT",
    "config_digest",
    "exit_on_config_error",
    "load_config",
    "load_config_or_exit",
    "parse_override",
    "with_value",
]

REPO_ROOT = data_root()  # the checkout, or the installed share/siamfollow
DEFAULT_CONFIG_PATH = REPO_ROOT / "configs" / "sim.yaml"
OVERRIDE_ORIGIN = "--set"

M = TypeVar("M", bound=BaseModel)
_FIELD_PREFIX = re.compile(r"^Value error, ([a-z_][a-z0-9_]*(?:\.[a-z_][a-z0-9_]*)*): (.+)$", re.S)


def parse_override(text: str) -> tuple[tuple[str, ...], Any]:
    """Split ``a.b.c=value`` into the key path and the YAML-parsed value."""
    key, sep, raw = text.partition("=")
    parts = tuple(p.strip() for p in key.split("."))
    if not sep or not key.strip() or any(not p for p in parts):
        raise ConfigError.single(OVERRIDE_ORIGIN, key.strip(), f"expected key=value, got {text!r}")
    try:
        value = yaml.safe_load(raw) if raw.strip() else None
    except yaml.YAMLError as exc:
        raise ConfigError.single(OVERRIDE_ORIGIN, ".".join(parts), f"bad value: {exc}") from exc
    return parts, value


def load_config(path: str | Path | None = None, overrides: Iterable[str] = ()) -> AppConfig:
    """Load, override, validate and resolve a config; raises ``ConfigError``."""
    if path is None and DEFAULT_CONFIG_PATH.is_file():
        path = DEFAULT_CONFIG_PATH
    origin = str(path) if path is not None else "<defaults>"
    data: dict[str, Any] = {}
    root_node: yaml.Node | None = None
    base_dir = Path.cwd()
    if path is not None:
        file_path = Path(path).expanduser()
        base_dir = file_path.resolve().parent
        data, root_node = _read_yaml(file_path, origin)
    overridden: set[tuple[str, ...]] = set()
    for text in overrides:
        keys, value = parse_override(text)
        _set_nested(data, keys, value)
        overridden.add(keys)
    try:
        config = AppConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_issues(exc, data, origin, root_node, overridden)) from exc
    return _resolve_paths(config, (), base_dir, overridden)


def with_value(model: M, dotted: str, value: Any, origin: str = "set") -> M:
    """A copy of ``model`` with one dotted field replaced and re-validated (bounds apply)."""
    keys = tuple(dotted.split("."))
    data = model.model_dump(mode="python")
    node: Any = data
    for k in keys[:-1]:
        if not isinstance(node, dict) or k not in node:
            raise ConfigError.single(origin, dotted, "unknown field")
        node = node[k]
    if not isinstance(node, dict) or keys[-1] not in node:
        raise ConfigError.single(origin, dotted, "unknown field")
    if isinstance(node[keys[-1]], dict):
        raise ConfigError.single(origin, dotted, "is a section, not a value")
    node[keys[-1]] = value
    try:
        return type(model).model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_issues(exc, data, origin, None, set())) from exc


def config_digest(config: BaseModel) -> str:
    """A short stable hash of a config's content (for summaries and recordings)."""
    text = json.dumps(config.model_dump(mode="json"), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def exit_on_config_error(error: ConfigError) -> NoReturn:
    """Print a config error to stderr and exit with status 2 (for CLI handlers)."""
    print(f"follow: {error}", file=sys.stderr)
    raise SystemExit(2)


def load_config_or_exit(path: str | Path | None, overrides: Iterable[str] = ()) -> AppConfig:
    """``load_config`` for CLI handlers: a bad config prints its error and exits 2."""
    try:
        return load_config(path, overrides)
    except ConfigError as exc:
        exit_on_config_error(exc)


def _read_yaml(file_path: Path, origin: str) -> tuple[dict[str, Any], yaml.Node | None]:
    try:
        text = file_path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError.single(origin, "", f"cannot read the file: {exc}") from exc
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError.single(origin, "", f"not valid YAML: {problem}", line) from exc
    if data is None:
        return {}, root
    if not isinstance(data, dict):
        raise ConfigError.single(origin, "", "the top level must be a mapping of sections", 1)
    if root is not None:
        _check_duplicates(root, (), origin)
    return data, root


def _check_duplicates(node: yaml.Node, path: tuple[str, ...], origin: str) -> None:
    if isinstance(node, yaml.MappingNode):
        seen: set[str] = set()
        for key_node, value_node in node.value:
            key = str(key_node.value)
            if key in seen:
                dotted = ".".join((*path, key))
                line = key_node.start_mark.line + 1
                raise ConfigError.single(origin, dotted, "duplicate key", line)
            seen.add(key)
            _check_duplicates(value_node, (*path, key), origin)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _check_duplicates(item, (*path, str(i)), origin)


def _set_nested(data: dict[str, Any], keys: tuple[str, ...], value: Any) -> None:
    node = data
    for i, k in enumerate(keys[:-1]):
        child = node.get(k)
        if child is None:
            child = node[k] = {}
        if not isinstance(child, dict):
            dotted = ".".join(keys[: i + 1])
            raise ConfigError.single(OVERRIDE_ORIGIN, ".".join(keys), f"{dotted} is not a section")
        node = child
    if keys[-1] == "type" and len(keys) > 1 and node.get("type") not in (None, value):
        node.clear()  # another kind of this section: the old kind's keys do not apply
    node[keys[-1]] = value


def _data_path(loc: tuple[int | str, ...], data: Any) -> tuple[str, ...]:
    """The key path in the raw data for a pydantic error location (union tags dropped)."""
    out: list[str] = []
    node = data
    for part in loc:
        if isinstance(node, Mapping):
            if part in node:
                out.append(str(part))
                node = node[part]
                continue
            if node.get("type") == part or part in ("function-after", "function-before"):
                continue  # a discriminated union's tag or a validator wrapper
            out.append(str(part))
            node = None
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            out.append(str(part))
            node = node[part]
        else:
            out.append(str(part))
            node = None
    return tuple(out)


def _line_of(root: yaml.Node | None, path: tuple[str, ...]) -> int | None:
    if root is None:
        return None
    node = root
    for depth, key in enumerate(path):
        if isinstance(node, yaml.MappingNode):
            for key_node, value_node in node.value:
                if str(key_node.value) == key:
                    node = value_node
                    break
            else:
                if depth == 0:
                    return None  # the section is not in the file at all (a default)
                break
        elif isinstance(node, yaml.SequenceNode) and key.isdigit() and int(key) < len(node.value):
            node = node.value[int(key)]
        else:
            break
    return node.start_mark.line + 1


def _reason(error: Mapping[str, Any]) -> str:
    kind = error.get("type", "")
    if kind == "extra_forbidden":
        return "unknown key"
    if kind == "missing":
        return "required, missing"
    msg = str(error.get("msg", "invalid")).removeprefix("Value error, ")
    value = error.get("input")
    if kind != "union_tag_invalid" and not isinstance(value, (dict, list)) and "input" in error:
        msg += f" (got {value!r})"
    return msg


def _issues(
    exc: ValidationError,
    data: Any,
    origin: str,
    root: yaml.Node | None,
    overridden: set[tuple[str, ...]],
) -> list[ConfigIssue]:
    issues = []
    for details in exc.errors():
        error: dict[str, Any] = dict(details)
        path = _data_path(tuple(error["loc"]), data)
        named = _FIELD_PREFIX.match(str(error.get("msg", "")))
        if named is not None:  # a model validator naming its field: "Value error, a.b: why"
            path = (*path, *named.group(1).split("."))
            error.update(msg=named.group(2), type="value_error")
            error.pop("input", None)
        from_override = any(path[: len(k)] == k or k[: len(path)] == path for k in overridden)
        if from_override and path:
            issues.append(ConfigIssue(".".join(path), _reason(error), OVERRIDE_ORIGIN))
        else:
            issues.append(ConfigIssue(".".join(path), _reason(error), origin, _line_of(root, path)))
    return issues


def _resolve_paths(
    model: M, prefix: tuple[str, ...], base_dir: Path, overridden: set[tuple[str, ...]]
) -> M:
    updates: dict[str, Any] = {}
    for name in type(model).model_fields:
        value = getattr(model, name)
        keys = (*prefix, name)
        new: Any
        if isinstance(value, BaseModel):
            new = _resolve_paths(value, keys, base_dir, overridden)
        elif isinstance(value, Path):
            new = value.expanduser()
            if not new.is_absolute():
                new = Path(os.path.normpath((Path.cwd() if keys in overridden else base_dir) / new))
        else:
            continue
        if new is not value:
            updates[name] = new
    return model.model_copy(update=updates) if updates else model
