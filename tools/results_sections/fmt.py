"""Number formats and markdown tables the sections share."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

Json = dict[str, Any]
Row = tuple[str, str, str, str]  # a headline row: figure, measured, target, holds


def num(x: float | None, digits: int = 2) -> str:
    """x with `digits` decimals; '-' where the JSON has no value (None or NaN)."""
    if x is None or math.isnan(x):
        return "-"
    return f"{x:.{digits}f}"


def milli(x: float | None, digits: int = 2) -> str:
    """A value in V, s or K shown in mV, ms or mK."""
    return num(None if x is None else x * 1e3, digits)


def percent(x: float | None, digits: int = 1) -> str:
    """A fraction shown in %."""
    return num(None if x is None else x * 100, digits)


def grouped(x: float) -> str:
    """A large count or rate with thousands separators and no decimals."""
    return f"{x:,.0f}"


def short_e(x: float) -> str:
    """Two significant digits in scientific form, as 8.7e-5."""
    mantissa, exponent = f"{x:.1e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def g(x: float) -> str:
    """A setting or target as written (1.5, 10, 0.25)."""
    return f"{x:g}"


def yes(flag: bool) -> str:
    """A bench's verdict."""
    return "yes" if flag else "no"


def share(flags: Iterable[bool]) -> str:
    """'k/n': how many of the flags are true."""
    seq = list(flags)
    return f"{sum(seq)}/{len(seq)}"


def table(head: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    """A markdown table."""
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def blocks(*parts: str) -> str:
    """Paragraphs and tables, a blank line between them (empty parts left out)."""
    return "\n\n".join(p for p in parts if p)
