"""Numbers as people read them: rounded to meaningful digits (JSON reports keep full precision),
and numbers as JSON holds them (`json_number`: rounded, null for NaN and infinity).

`significant(20.000000036326934)` is "20", `significant(0.0523)` "0.0523",
`significant(3.897e-3 * 1e3, 3)` "3.9". An integer part is never rounded away (1234.5 with 3
digits is "1234"), trailing zeros are dropped, and very large or small magnitudes use an
exponent.
"""

from __future__ import annotations

import math


def significant(x: float, digits: int = 4) -> str:
    """`x` with `digits` significant digits (at least its whole integer part)."""
    x = float(x)
    if not math.isfinite(x):
        return str(x)
    if x == 0.0:
        return "0"
    magnitude = math.floor(math.log10(abs(x)))
    if magnitude >= 9 or magnitude < -4:
        return f"{x:.{max(digits - 1, 0)}e}"
    decimals = max(digits - 1 - magnitude, 0)
    text = f"{round(x, decimals):.{decimals}f}"
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def json_number(x: float, digits: int = 4) -> float | None:
    """`x` rounded to `digits` decimals, or None (JSON null) if it is not finite."""
    x = float(x)
    return round(x, digits) if math.isfinite(x) else None
