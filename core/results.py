"""The one result type of every analysis.

Every run function of :mod:`autobalancer.shaft` and :mod:`autobalancer.friction` returns
a :class:`Result`: its numbers as attributes (NumPy arrays, SI units), and

- :meth:`Result.to_dict`: the JSON-ready dictionary (what ``autobalancer COMMAND --json``
  prints; floats, lists and None where a value does not exist) whose keys and units
  :meth:`Result.schema` describes as a JSON Schema;
- :meth:`Result.columns` / :meth:`Result.to_frame` / :meth:`Result.to_csv`: the result as a
  table of equal-length columns (one row per grid point, speed, run or sample), written by
  the one CSV writer :func:`write_csv`;
- :meth:`Result.save`: to ``.json``, ``.csv``, or a figure (``.png``, ``.svg``, ``.html``);
- :meth:`Result.plot`: its figure (HoloViews), from :mod:`autobalancer.views`, imported
  only then (the solvers never load the plotting libraries).

Missing values are NaN in the arrays and in the tables, and become None once, in
:func:`jsonable`, on their way to JSON. Only the keys a result names in
:attr:`Result.MISSING` may be missing; a NaN or an infinity anywhere else (an overflow on
extreme inputs) makes :meth:`Result.to_dict` raise
:class:`~autobalancer.errors.NonFiniteError` naming the key, so no result ever shows
``null`` for a number it promises.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping, Sequence
from fnmatch import fnmatchcase
from pathlib import Path
from typing import IO, Any, ClassVar

import numpy as np

from autobalancer.errors import AutobalancerError, NonFiniteError, ParameterError

__all__ = ["Result", "Table", "grid_table", "jsonable", "non_finite", "write_csv"]

#: A table: column name -> equal-length 1-D values (numbers, bools or text).
Table = dict[str, Sequence[Any]]


def jsonable(value: Any) -> Any:
    """``value`` with NumPy scalars and arrays as Python numbers and lists, tuples as
    lists, and NaN or infinite floats as None (JSON has no NaN)."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    return value


def non_finite(value: Any, missing: frozenset[str] = frozenset(), key: str = "") -> str | None:
    """The first key (dotted: ``runs.settle_time``; a list's items under the list's key)
    under which ``value`` holds a NaN or an infinity that no pattern of ``missing``
    (:func:`fnmatch.fnmatchcase`, e.g. ``runs.speed*``) allows; None if there is none."""
    if isinstance(value, Mapping):
        for k, v in value.items():
            found = non_finite(v, missing, f"{key}.{k}" if key else str(k))
            if found is not None:
                return found
        return None
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "fc" or np.isfinite(value).all():
            return None
        return None if _allowed(key, missing) else key
    if isinstance(value, list | tuple):
        for v in value:
            found = non_finite(v, missing, key)
            if found is not None:
                return found
        return None
    if isinstance(value, float | np.floating | complex | np.complexfloating):
        if np.isfinite(value) or _allowed(key, missing):
            return None
        return key
    return None


def _allowed(key: str, missing: frozenset[str]) -> bool:
    return any(fnmatchcase(key, pattern) for pattern in missing)


def _cell(value: Any) -> str:
    """One CSV cell: integers and bools as integers, floats to 10 significant digits,
    missing values (None, NaN) as ``nan``."""
    if isinstance(value, bool | np.bool_ | int | np.integer):
        return str(int(value))
    if value is None:
        return "nan"
    if isinstance(value, float | np.floating):
        return f"{float(value):.10g}"
    return str(value)


def grid_table(beta1: Any, beta2: Any, in_set: Any, **values: Any) -> Table:
    """One row per point of a (beta1, beta2) grid map: beta1, beta2 (rad), in_set (0/1)
    and each of ``values`` (maps indexed [beta1, beta2])."""
    b1, b2 = np.meshgrid(beta1, beta2, indexing="ij")
    table: Table = {"beta1": b1.ravel(), "beta2": b2.ravel()}
    table["in_set"] = np.asarray(in_set).ravel().astype(int)
    table.update({name: np.asarray(v).ravel() for name, v in values.items()})
    return table


def write_csv(table: Table, target: str | os.PathLike | IO[str] | None = None) -> str | None:
    """Write ``table`` as CSV with a header row to the path or open text file ``target``;
    with no target, return the CSV text."""
    columns = [c if isinstance(c, list) else np.asarray(c).ravel() for c in table.values()]
    lengths = {len(c) for c in columns}
    if len(lengths) > 1:
        raise AutobalancerError(f"data columns of unequal length {sorted(lengths)}")
    if target is None:
        buffer = io.StringIO()
        _write_rows(table.keys(), columns, buffer)
        return buffer.getvalue()
    if hasattr(target, "write"):
        _write_rows(table.keys(), columns, target)  # type: ignore[arg-type]
        return None
    path = Path(target)
    try:
        with path.open("w", newline="", encoding="utf-8") as fh:
            _write_rows(table.keys(), columns, fh)
    except OSError as exc:
        raise AutobalancerError(f"cannot write {path}: {exc.strerror or exc}") from None
    return None


def _write_rows(names: Any, columns: list, fh: IO[str]) -> None:
    writer = csv.writer(fh, lineterminator="\n")
    writer.writerow(names)
    for row in zip(*columns, strict=True):
        writer.writerow([_cell(v) for v in row])


class Result:
    """Base of every analysis result (subclasses are frozen dataclasses).

    A subclass defines ``FIELDS`` (the keys of :meth:`to_dict`, each with its meaning and
    unit), :meth:`_dict` (those values; NumPy and NaN allowed) and :meth:`columns`.
    """

    #: Key of :meth:`to_dict` -> its meaning and unit (the JSON Schema's descriptions).
    FIELDS: ClassVar[Mapping[str, str]] = {}
    #: Keys of :attr:`FIELDS` that only some results have.
    OPTIONAL: ClassVar[frozenset[str]] = frozenset()
    #: Keys whose values may be missing (NaN in the arrays, null in JSON), as patterns of
    #: dotted keys (``runs.settle_time``, ``runs.speed*``; a list's items count under the
    #: list's key). A NaN or infinity under any other key is an error (:meth:`to_dict`).
    MISSING: ClassVar[frozenset[str]] = frozenset()

    def _dict(self) -> dict[str, Any]:
        raise NotImplementedError

    def columns(self) -> Table:
        """The result as a table of equal-length columns (SI units, NaN where missing)."""
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        """The result as JSON-ready Python values (keys: :attr:`FIELDS`), SI units; None
        only where :attr:`MISSING` allows a value to be missing.

        Raises :class:`~autobalancer.errors.NonFiniteError` where any other value is NaN
        or infinite (an overflow of extreme inputs)."""
        values = self._dict()
        key = non_finite(values, self.MISSING)
        if key is not None:
            raise NonFiniteError(
                f"the result '{key}' is not a finite number: the parameters are beyond what "
                "the model computes in floating point (choose values nearer their typical "
                "ranges)"
            )
        return jsonable(values)

    @classmethod
    def schema(cls) -> dict[str, Any]:
        """The JSON Schema of :meth:`to_dict`: an object with every key of :attr:`FIELDS`."""
        return {
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": cls.__name__,
            "description": (cls.__doc__ or "").strip().split("\n\n")[0],
            "type": "object",
            "properties": {key: {"description": text} for key, text in cls.FIELDS.items()},
            "required": [key for key in cls.FIELDS if key not in cls.OPTIONAL],
        }

    def to_frame(self):
        """:meth:`columns` as a pandas DataFrame (pandas is imported here)."""
        import pandas as pd

        return pd.DataFrame(self.columns())

    def to_csv(self, path: str | os.PathLike | None = None) -> str | None:
        """:meth:`columns` as CSV at ``path`` (or returned as text without one)."""
        return write_csv(self.columns(), path)

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON text."""
        return json.dumps(self.to_dict(), indent=2, allow_nan=False)

    def plot(self, **options: Any):
        """The figure of this result (a HoloViews object; ``options`` as the view takes
        them), from :mod:`autobalancer.views`."""
        from autobalancer import views

        return views.figure(self, **options)

    def save(self, path: str | os.PathLike, **options: Any) -> Path:
        """Write the result by the suffix of ``path``: ``.json`` (:meth:`to_dict`), ``.csv``
        (:meth:`to_csv`), ``.png``/``.svg``/``.html`` (:meth:`plot`, with its table next
        to it as ``.csv``). Returns the path."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix == ".json":
            try:
                path.write_text(self.to_json() + "\n", encoding="utf-8")
            except OSError as exc:
                raise AutobalancerError(f"cannot write {path}: {exc.strerror or exc}") from None
        elif suffix == ".csv":
            self.to_csv(path)
        elif suffix in (".png", ".svg", ".html"):
            from autobalancer import views

            views.render(self.plot(**options), suffix[1:], path)
            self.to_csv(path.with_suffix(".csv"))
        else:
            raise ParameterError(
                f"cannot save to '{path.name}': give a .json, .csv, .png, .svg or .html path"
            )
        return path
