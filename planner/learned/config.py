"""Training configurations from a TOML file and the command line, checked in one line each.

Shared by the pointer networks' ``TrainConfig`` and the attention model's ``PomoTrainConfig``:
their types and ranges, the file's keys, the options given over them, and a resumed run's
settings held to its checkpoint's.
"""

from __future__ import annotations

import tomllib
import typing
from collections.abc import Callable, Mapping
from dataclasses import fields
from pathlib import Path

from safpick.planner.learned.training import resolve_device
from safpick.sim.atomic import read_user_text

ConfigT = typing.TypeVar("ConfigT")
"""A training configuration class: planner.ptrnet.train.TrainConfig or planner.pomo.config.PomoTrainConfig."""


def check_types(config: object, types: Mapping[str, type]) -> None:
    """Refuse a setting of a training configuration dataclass that is not of its type, in one line
    naming it (an int passes for a float; a bool for nothing)."""
    for f in fields(config):
        value, kind = getattr(config, f.name), types[f.name]
        ok = isinstance(value, int | float) if kind is float else isinstance(value, kind)
        if not ok or isinstance(value, bool):
            raise ValueError(f"{f.name} must be {kind.__name__}, got {value!r}")


def check_ranges(config: object, ranges: Mapping[str, tuple[float, float]]) -> None:
    """Refuse a number of a training configuration outside its range (both ends included)."""
    for key, (low, high) in ranges.items():
        value = getattr(config, key)
        if not low <= value <= high:  # NaN fails; a huge int compares where isfinite overflows
            raise ValueError(f"{key} must lie in [{low!r}, {high!r}], got {value!r}")


OVERRIDABLE = ("variant", "steps", "seed", "batch", "n", "distribution", "objective")
"""Settings given on the command line (``safpick train --steps`` ...) over the config file's; a
model without one of them (the pointer networks have no ``distribution``) is refused by the CLI."""


def read_config_file(path: Path | str, config_class: type) -> dict[str, object]:
    """A TOML file of ``config_class`` keys; a missing, malformed or misspelt one is refused."""
    text = read_user_text(Path(path), "training configuration")  # bounded: /dev/zero is refused
    try:
        values = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: malformed TOML: {exc}") from None
    known = {f.name for f in fields(config_class)}
    model = None if "variant" in known else getattr(config_class, "variant", None)
    if model is not None and "variant" in values:  # the file names its model (variant = "pomo")
        if values["variant"] != model:
            raise ValueError(
                f"{path}: variant = {values['variant']!r}, but this configuration is for {model!r}"
            )
        values = {k: v for k, v in values.items() if k != "variant"}
    for key in values:
        if key not in known:
            accepted = sorted(known | ({"variant"} if model else set()))
            raise ValueError(f"{path}: unknown key '{key}' (known: {', '.join(accepted)})")
    return values


def resolve_config(
    config_file: Path | str | None,
    overrides: Mapping[str, object | None],
    out: Path | str,
    config_class: type[ConfigT],
    load: Callable[[Path], dict],
    resume: bool = False,
    device: str = "cpu",
) -> ConfigT:
    """The run's configuration: the file's settings, then the ``overrides`` that are not None; on
    ``resume`` the checkpoint's own settings, of which only ``steps`` may be changed.
    ``config_class`` and ``load`` are the model's configuration class and checkpoint reader.

    Refuses, with a one-line ``ValueError`` naming the file or the option, a bad setting or device,
    and a resume without ``out/latest.pt`` or one whose settings contradict the checkpoint's.
    """
    from_file = read_config_file(config_file, config_class) if config_file else {}
    known = {f.name for f in fields(config_class)}
    given = {k: v for k, v in overrides.items() if k in OVERRIDABLE and k in known and v is not None}
    values = {**from_file, **given}
    if resume:
        values = _resumed_values(Path(out) / "latest.pt", values, config_class, load)
    try:
        config = config_class(**values)
        if not resume and hasattr(config, "check_unread"):  # a setting this run would not read
            config.check_unread(values.keys())
    except ValueError as exc:
        key = str(exc).split(" ", 1)[0]
        where = f"--{key} {given[key]}" if key in given else (str(config_file) if key in from_file else "")
        where = where or (str(Path(out) / "latest.pt") if resume else "")
        raise ValueError(f"{where}: {exc}" if where else str(exc)) from None
    resolve_device(device)
    return config


def _resumed_values(
    latest: Path,
    values: Mapping[str, object],
    config_class: type,
    load: Callable[[Path], dict],
) -> dict[str, object]:
    """A resumed run's settings: its checkpoint's, with only ``steps`` taken from ``values`` (the
    file's and the options'); any other setting given must agree with the checkpoint's."""
    if not latest.exists():
        raise ValueError(f"--resume: {latest} does not exist")
    saved = load(latest).get("train_config")
    known = {f.name for f in fields(config_class)}
    # A setting added since the run began is absent from its checkpoint: the class default holds.
    if not isinstance(saved, dict) or not set(saved) <= known:
        raise ValueError(f"{latest}: its train_config is not a training configuration of this version")
    defaults = {f.name: f.default for f in fields(config_class)}
    trained = {**defaults, **saved}  # a setting added since the run began: the default it trained with
    for key, value in values.items():
        if key != "steps" and value != trained[key]:
            option = f"--{key} {value}" if key in OVERRIDABLE else f"{key} = {value!r}"
            raise ValueError(
                f"{option}: {latest} was trained with {key} = {trained[key]!r}; a resumed run keeps its "
                "configuration"
            )
    return {**saved, **({"steps": values["steps"]} if "steps" in values else {})}
