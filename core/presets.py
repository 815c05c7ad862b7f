"""Parameter presets: TOML files in ``assets/presets/``, installed as ``autobalancer.preset_files``,
and the user's own preset files.

A preset file names its ``model``, a ``title``, a ``[parameters]`` table and may carry an
``[initial]`` table (initial conditions, as data). The default preset of each model
(:data:`DEFAULTS`) also has a ``[views]`` table: the grids and ranges the plots show unless
told otherwise (:func:`views`), for the dashboard and the export. :func:`load` takes a
shipped preset's name or the path of a file (what the dashboard's *Download parameters*
writes, or one written by hand; see docs/presets.md); an error in a file names the file,
the key and its line.
"""

from __future__ import annotations

import os
import re
import tomllib
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from autobalancer.errors import PresetError
from autobalancer.friction.params import FrictionParams
from autobalancer.parameters import ParameterSet
from autobalancer.shaft.params import ShaftParams

__all__ = [
    "DEFAULTS",
    "MODELS",
    "Preset",
    "available",
    "is_path",
    "load",
    "parse",
    "shaft_speeds",
    "views",
]

#: Parameter class of each model name a preset may give.
MODELS: dict[str, type[ParameterSet]] = {
    FrictionParams.model: FrictionParams,
    ShaftParams.model: ShaftParams,
}

#: The preset every analysis, view and page of a model starts from.
DEFAULTS: dict[str, str] = {FrictionParams.model: "cd-drive", ShaftParams.model: "flexible-shaft"}

#: The keys and tables a preset file may have at its top level.
TOP_LEVEL = ("model", "title", "parameters", "initial", "views")


@dataclass(frozen=True)
class Preset:
    """A named, validated parameter set and the extra tables of its file."""

    name: str
    title: str
    params: ParameterSet
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def model(self) -> str:
        return self.params.model


def available() -> list[str]:
    """Names of the presets shipped with the package, sorted."""
    folder = resources.files("autobalancer.preset_files")
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def is_path(name: str | os.PathLike) -> bool:
    """Whether ``name`` is the path of a preset file, not a shipped preset's name: it ends
    in ``.toml`` or has a directory part."""
    text = os.fspath(name)
    return text.endswith(".toml") or os.sep in text or "/" in text


def load(name: str | os.PathLike) -> Preset:
    """Load and validate a shipped preset by name, or a preset file by its path
    (:func:`is_path`)."""
    if is_path(name):
        path = Path(name)
        try:
            text = path.read_text("utf-8")
        except UnicodeDecodeError:
            raise PresetError(f"preset file '{path}' is not UTF-8 text") from None
        except OSError as exc:
            raise PresetError(f"cannot read preset file '{path}': {exc.strerror}") from None
        return parse(text, str(path))
    names = available()
    if name not in names:
        raise PresetError(
            f"unknown preset '{name}'; available: {', '.join(names)} (or a file: PATH.toml)"
        )
    text = resources.files("autobalancer.preset_files").joinpath(f"{name}.toml").read_text("utf-8")
    return parse(text, name)


def parse(text: str, name: str = "<string>") -> Preset:
    """Parse preset TOML text; malformed content raises :class:`PresetError` naming
    ``name``, the key and the line where it can."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PresetError(f"preset '{name}' is not valid TOML: {exc}") from None
    for key in data:
        if key not in TOP_LEVEL:
            raise PresetError(
                f"preset '{name}'{_at(text, None, key)}: unknown key or table '{key}'; "
                f"a preset has {', '.join(TOP_LEVEL)}"
            )
    model = data.pop("model", None)
    if model not in MODELS:
        raise PresetError(
            f"preset '{name}'{_at(text, None, 'model')} must set model to one of "
            f"{', '.join(MODELS)} (got {model!r})"
        )
    title = data.pop("title", name)
    values = data.pop("parameters", None)
    if not isinstance(values, dict):
        raise PresetError(f"preset '{name}' has no [parameters] table")
    try:
        params = MODELS[model].from_mapping(values)
    except ValueError as exc:
        named = re.search(r"parameter '(\w+)'", str(exc))
        where = _at(text, "parameters", named.group(1)) if named else ""
        raise PresetError(f"preset '{name}'{where}: {exc}") from None
    return Preset(name=name, title=str(title), params=params, extra=data)


def _at(text: str, table: str | None, key: str) -> str:
    """``", line N"`` of ``key`` in ``table`` (None: the top level) of preset ``text``, or
    ``""`` if it is not written there as ``key = ...`` (or as the table ``[key]``)."""
    current = None
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        header = re.fullmatch(r"\[\s*([\w.-]+)\s*\]\s*(#.*)?", stripped)
        if header:
            current = header.group(1)
            if table is None and current == key:
                return f", line {number}"
        elif current == table and re.match(rf"{re.escape(key)}\s*=", stripped):
            return f", line {number}"
    return ""


@cache
def views(model: str) -> dict[str, Any]:
    """The ``[views]`` table of the model's default preset: numbers, and ranges
    ``[start, stop, count]`` as tuples ``(float, float, int)``."""
    table = load(DEFAULTS[model]).extra.get("views")
    if not isinstance(table, dict):
        raise PresetError(f"preset '{DEFAULTS[model]}' has no [views] table")
    out: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, list):
            if len(value) != 3:
                raise PresetError(f"views.{key} must be [start, stop, count] (got {value!r})")
            out[key] = (float(value[0]), float(value[1]), int(value[2]))
        else:
            out[key] = value
    return out


#: A rotor's stability diagram reaches this multiple of its operating speed at least.
SPEED_MARGIN = 1.1


def shaft_speeds(omega: float) -> tuple[float, float, int]:
    """The speeds of the stability diagram of a rotor operating at ``omega`` (rad/s):
    ``(start, stop, count)``, rad/s. The default preset's ``speeds`` (10 to 330 rad/s for
    paper 000's rotor), reaching twice ``omega`` instead where :data:`SPEED_MARGIN` times
    ``omega`` lies beyond them (a machine of one's own, such as ``ross-example`` at
    600 rad/s: 10 to 1200 rad/s)."""
    start, stop, count = views(ShaftParams.model)["speeds"]
    if SPEED_MARGIN * omega > stop:
        stop = 2.0 * omega
    return start, stop, count


def shaft_drags(params: ShaftParams) -> tuple[float, float, int]:
    r"""The ball drags of the (ω, D) stability map of a rotor: ``(start, stop, count)``,
    N m s. The default preset's ``map_dampings`` (0 to 10 N m s for paper 000's rotor)
    taken as a nondimensional range: D over the drag scale :math:`m\rho^2\omega` of the
    balls (kg m² /s: the drag whose time :math:`m\rho^2/D` is one radian of the rotor at
    its operating speed ω; the largest over the balancers) is the same for every rotor,
    and the map reaches at least 1.25 times the rotor's own largest D. Paper 000's rotor
    keeps 0 to 10 N m s; ``ross-example`` (50 g balls on 80 mm races at 600 rad/s) gets
    0 to 0.87 N m s."""
    default = load(DEFAULTS[ShaftParams.model]).params
    start, stop, count = views(ShaftParams.model)["map_dampings"]

    def scale(p: ShaftParams) -> float:
        return max(m * r**2 * p.omega for m, r in zip(p.ball_mass, p.race_radius, strict=True))

    if not params.balancers or scale(params) <= 0:
        return start, stop, count
    ratio = scale(params) / scale(default)
    return start * ratio, max(stop * ratio, 1.25 * max(params.ball_damping)), count
