"""Validating a parsed document (a YAML or JSON mapping) one field at a time.

`Fields` reads each field of a mapping and names any problem by the document's origin
(its file) and the field's dotted path, on one line:
``cell.yaml: grid.soc: must be strictly increasing, got [...]``. The error type is the
caller's (each document kind has its own), so a command can tell whose input was wrong.
Reading the file is the edge's job (`packtherm.drivers.yaml_file`).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

_REQUIRED = object()


def nearest(word: object, known: Iterable[str]) -> str:
    """'; did you mean X?' for the known word closest to `word`, or ''."""
    close = difflib.get_close_matches(str(word), list(known), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


class Fields:
    """A mapping read field by field; errors name `origin` and the field's dotted path."""

    def __init__(
        self,
        doc: Any,
        error: type[Exception],
        origin: str,
        path: str = "",
        defaults: Mapping[str, Any] | None = None,
    ) -> None:
        """`defaults` are the values of keys the document leaves out (where a read names
        no default of its own), so a document kind states its defaults once."""
        self.error = error
        self.origin = origin
        self.path = path
        self.defaults = dict(defaults or {})
        if not isinstance(doc, Mapping):
            where = path or "top level"
            raise error(f"{origin}: {where}: must be a mapping, got {doc!r}")
        self.doc = doc

    def where(self, key: str) -> str:
        """The dotted path of `key` in this mapping."""
        return f"{self.path}.{key}" if self.path else key

    def fail(self, key: str, message: str) -> Exception:
        """The error for `key` (to raise)."""
        return self.error(f"{self.origin}: {self.where(key)}: {message}")

    def has(self, key: str) -> bool:
        return key in self.doc

    def raw(self, key: str, default: Any = _REQUIRED) -> Any:
        """The value as parsed; a missing required key is an error."""
        if key in self.doc:
            return self.doc[key]
        if default is _REQUIRED:
            if key in self.defaults:
                return self.defaults[key]
            raise self.fail(key, "missing")
        return default

    def section(
        self, key: str, default: Any = _REQUIRED, defaults: Mapping[str, Any] | None = None
    ) -> Fields:
        """A nested mapping, read the same way (with its own `defaults`)."""
        return Fields(self.raw(key, default), self.error, self.origin, self.where(key), defaults)

    def reject_unknown(self, known: Iterable[str]) -> None:
        """An error for the first key that is not in `known`, listing the known ones and
        naming the nearest (a typo's likely intent)."""
        allowed = [str(k) for k in known]
        for key in self.doc:
            if key not in allowed:
                raise self.fail(
                    str(key), f"unknown key (known: {', '.join(allowed)}){nearest(key, allowed)}"
                )

    def number(
        self,
        key: str,
        default: Any = _REQUIRED,
        *,
        gt: float | None = None,
        ge: float | None = None,
        le: float | None = None,
        integer: bool = False,
    ) -> float:
        """A finite number (an int with `integer`), optionally bounded: > gt, >= ge, <= le."""
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.fail(key, f"must be a finite number, got {v!r}")
        if integer and not isinstance(v, int):
            raise self.fail(key, f"must be an integer, got {v!r}")
        if gt is not None and not v > gt:
            raise self.fail(key, f"must be > {gt:g}, got {v!r}")
        if ge is not None and not v >= ge:
            raise self.fail(key, f"must be >= {ge:g}, got {v!r}")
        if le is not None and not v <= le:
            raise self.fail(key, f"must be <= {le:g}, got {v!r}")
        return v if integer else float(v)

    def text(self, key: str, default: Any = _REQUIRED, choices: Iterable[str] | None = None) -> str:
        """A non-empty string, optionally one of `choices`."""
        v = self.raw(key, default)
        options = None if choices is None else list(choices)
        if options is not None and v not in options:
            raise self.fail(key, f"must be one of {', '.join(options)}, got {v!r}")
        if not isinstance(v, str) or not v.strip():
            raise self.fail(key, f"must be a non-empty string, got {v!r}")
        return v

    def array(self, key: str, ndim: int) -> NDArray[np.float64]:
        """A finite numeric array of `ndim` dimensions."""
        v = self.raw(key)
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise self.fail(key, "must be a numeric array") from None
        if a.ndim != ndim:
            raise self.fail(key, f"must have {ndim} dimension(s), got {a.ndim}")
        if not np.all(np.isfinite(a)):
            raise self.fail(key, "contains NaN or infinity")
        return a
