"""Reading, validating, changing and writing configs.

An unknown or misspelt key is an error that names the key and the closest valid one, so a typo
never silently falls back to a default.
"""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from panomap.config.strict_yaml import strict_load
from panomap.config.tree import CONFIG_DIR, Config
from panomap.errors import ConfigError


def _section_fields(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str]:
    """The valid field names at ``loc`` (the path of the offending key's parent)."""
    for part in loc:
        field = model.model_fields.get(str(part))
        if field is None or not isinstance(field.annotation, type):
            return []
        if not issubclass(field.annotation, BaseModel):
            return []
        model = field.annotation
    return list(model.model_fields)


def _explain(err: ValidationError, source: str) -> str:
    first = err.errors()[0]
    loc = tuple(first["loc"])
    key = ".".join(str(p) for p in loc)
    if first["type"] == "extra_forbidden":
        valid = _section_fields(Config, loc[:-1])
        close = difflib.get_close_matches(str(loc[-1]), valid, n=1, cutoff=0.5)
        hint = f"; did you mean '{close[0]}'?" if close else f"; valid keys are {', '.join(valid)}."
        return f"{source}: unknown key '{key}'{hint}"
    where = f"'{key}'" if key else "the config"
    return f"{source}: {where} is invalid: {first['msg']}."


def _merged(base: dict[str, Any], changes: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merged(out[key], value)
        else:
            out[key] = value
    return out


def config_from_dict(data: dict[str, Any], source: str = "config") -> Config:
    """Validate a plain dict (e.g. parsed YAML) into a :class:`Config`: the default preset with
    the keys ``data`` gives replaced."""
    try:
        defaults = Config().model_dump() if data else {}
        return Config.model_validate(_merged(defaults, data))
    except ValidationError as err:
        raise ConfigError(_explain(err, source)) from None


def with_overrides(cfg: Config, source: str, **sections: dict[str, Any]) -> Config:
    """A validated copy of ``cfg`` with ``sections[name][key]`` set, e.g. from command options.

    ``model_copy(update=...)`` would skip validation; this refuses a bad value or an unknown
    section or key with the same one-sentence :class:`ConfigError` as a bad YAML file.
    """
    data = cfg.model_dump()
    for name, values in sections.items():
        data.setdefault(name, {}).update(values)
    return config_from_dict(data, source)


def with_assignments(cfg: Config, assignments: list[str] | tuple[str, ...],
                     source: str = "--set") -> Config:
    """A validated copy of ``cfg`` with ``section.key=value`` assignments applied.

    Values are read as YAML scalars or lists (``8``, ``1e-3``, ``null``, ``true``, ``[0.1, 0.2]``),
    so ``--set train.num_threads=2`` and ``--set mesh.mask_distance_m=null`` both work.
    """
    sections: dict[str, dict[str, Any]] = {}
    for item in assignments:
        key, sep, text = item.partition("=")
        section, dot, field = key.strip().partition(".")
        if not sep or not dot or not section or not field or "." in field:
            raise ConfigError(f"{source} {item!r}: write section.key=value, e.g. "
                              "train.num_threads=2.")
        try:
            value = strict_load(text)
        except yaml.YAMLError:
            raise ConfigError(f"{source} {item!r}: the value is not valid YAML.") from None
        sections.setdefault(section, {})[field] = value
    return with_overrides(cfg, source, **sections) if sections else cfg


def _yaml_problem(err: Exception) -> str:
    """What is wrong, short: a duplicate key or the nesting by name, else the error's type."""
    problem = getattr(err, "problem", None) or (str(err) if type(err) is yaml.YAMLError else "")
    mark = getattr(err, "problem_mark", None)
    where = f" at line {mark.line + 1}" if mark is not None else ""
    return f"{problem}{where}" if problem else err.__class__.__name__


def resolve_config_path(name_or_path: str | Path) -> Path:
    """A path as given, or a preset name from ``configs/`` (e.g. ``cpu`` or ``paper.yaml``)."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    preset = CONFIG_DIR / (path.name if path.suffix else f"{path.name}.yaml")
    if preset.is_file():
        return preset
    presets = ", ".join(sorted(p.stem for p in CONFIG_DIR.glob("*.yaml")))
    raise ConfigError(f"{name_or_path}: no such config file or preset (presets: {presets}).")


def load_config(name_or_path: str | Path | None = None) -> Config:
    """Load a YAML config (path or preset name) over the defaults; ``None`` gives the defaults
    (``Config()``, the cpu preset)."""
    if name_or_path is None:
        return Config()
    path = resolve_config_path(name_or_path)
    try:
        data = strict_load(path.read_text()) or {}
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        raise ConfigError(f"{path}: is not valid YAML ({_yaml_problem(err)}).") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: must hold a mapping of sections, not {type(data).__name__}.")
    return config_from_dict(data, source=str(path))


def dump_config(cfg: Config, path: Path | None = None) -> str:
    """The config as YAML with every field; written to ``path`` when given (atomically)."""
    text = yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False)
    if path is not None:
        from panomap.io.atomic import atomic_write_text

        atomic_write_text(path, text)
    return text
