"""Loading a run's saved ``config.yaml``: against the schema, never silently completed.

A training run saves its resolved configuration; later stages (selection, evaluation, roll-outs, resumes) rebuild
the environment from it. A file written by an older version may lack keys the schema has since gained, or carry
keys it has since dropped. :func:`load_saved_config` fills the missing ones from the schema's defaults and drops
the unknown ones, and says which in one line, so that a run evaluated from an old file never takes another
value unnoticed.
"""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from legged_design.errors import InputError


class SavedConfigError(InputError, ValueError):
    """A saved ``config.yaml`` cannot be read (the message names the file and what is wrong)."""


def _schema_fields(schema: type) -> dict[str, Any]:
    hints = typing.get_type_hints(schema)
    return {f.name: hints[f.name] for f in dataclasses.fields(schema)}


def missing_keys(node: Any, schema: type, prefix: str = "") -> list[str]:
    """Dotted keys of ``schema`` that the mapping ``node`` lacks (nested dataclasses walked; free-form maps such as
    reward weights or observation terms are not, their keys are the data)."""
    out: list[str] = []
    for name, tp in _schema_fields(schema).items():
        if name not in node:
            out.append(f"{prefix}{name}")
        elif dataclasses.is_dataclass(tp) and isinstance(node[name], DictConfig | dict):
            out += missing_keys(node[name], tp, f"{prefix}{name}.")
    return out


def unknown_keys(node: Any, schema: type, prefix: str = "") -> list[str]:
    """Dotted keys of the mapping ``node`` that ``schema`` does not define."""
    fields = _schema_fields(schema)
    out: list[str] = []
    for name in list(node.keys()):
        tp = fields.get(str(name))
        if tp is None:
            out.append(f"{prefix}{name}")
        elif dataclasses.is_dataclass(tp) and isinstance(node[name], DictConfig | dict):
            out += unknown_keys(node[name], tp, f"{prefix}{name}.")
    return out


def _delete(node: DictConfig, dotted: str) -> None:
    *parents, leaf = dotted.split(".")
    for p in parents:
        node = node[p]
    del node[leaf]


def load_saved_config(path: str | Path, schema: type | None = None, quiet: bool = False) -> DictConfig:
    """The saved configuration at ``path`` as a DictConfig typed by the root schema (or ``schema``).

    Keys the file lacks are filled from the schema's defaults and keys the schema no longer has are dropped; both
    are named in one printed line (unless ``quiet``). An unreadable file raises :class:`SavedConfigError`."""
    from legged_design.config.schema import Config

    schema = schema or Config
    path = Path(path)
    if not path.is_file():
        raise SavedConfigError(f"{path}: no saved configuration there; run the stage that writes it first")
    try:
        saved = OmegaConf.load(path)
    except Exception as err:  # noqa: BLE001 - yaml and OmegaConf raise many types for a damaged file
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise SavedConfigError(f"{path} ({path.stat().st_size} bytes) is not a readable configuration: {first}; "
                               "delete the run directory's stage output and run the stage again") from None
    if not isinstance(saved, DictConfig):
        raise SavedConfigError(f"{path} holds no configuration mapping; delete it and run the stage again")
    return filled(saved, schema, quiet=quiet, where=str(path))


def filled(saved: Any, schema: type | None = None, quiet: bool = True, where: str = "a saved configuration"
           ) -> DictConfig:
    """A saved configuration (a DictConfig or mapping, as ``config.yaml`` holds it) typed by the root schema (or
    ``schema``): keys it lacks filled from the schema's defaults, keys the schema no longer has dropped, both named
    in one printed line unless ``quiet``."""
    from legged_design.config.schema import Config

    schema = schema or Config
    saved = saved.copy() if isinstance(saved, DictConfig) else OmegaConf.create(saved)
    path = where
    unknown = unknown_keys(saved, schema)
    for key in unknown:
        _delete(saved, key)
    missing = missing_keys(saved, schema)
    if (missing or unknown) and not quiet:
        parts = []
        if missing:
            parts.append(f"lacks {', '.join(missing[:6])}{' …' if len(missing) > 6 else ''} (filled from the schema "
                         "defaults)")
        if unknown:
            parts.append(f"has {', '.join(unknown[:6])}{' …' if len(unknown) > 6 else ''} (no longer in the schema, "
                         "dropped)")
        print(f"[config] note: {path} was saved by another version: {'; '.join(parts)}")
    try:
        return typing.cast(DictConfig, OmegaConf.merge(OmegaConf.structured(schema), saved))
    except Exception as err:  # noqa: BLE001 - OmegaConf validation errors
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise SavedConfigError(f"{path} does not fit the configuration schema: {first}") from None
