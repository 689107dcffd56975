"""The PyBaMM calls whose signature differs between the releases packtherm supports.

`ParameterValues.update` took `check_already_exists=True` (every key must exist) up to
PyBaMM 26.10; 26.12 replaced it with the keyword-only `strict=False` (new keys allowed by
default). Both are spoken here, so the parameter set and the Thevenin cross-check say
once what they mean: `new_keys=False` catches a misspelt parameter name, `new_keys=True`
adds parameters the base set lacks.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Mapping
from typing import Any


@functools.cache
def _update_keyword(update: Any) -> str:
    params = inspect.signature(update).parameters
    for keyword in ("strict", "check_already_exists"):
        if keyword in params:
            return keyword
    raise TypeError(
        "PyBaMM's ParameterValues.update takes neither 'strict' nor 'check_already_exists' "
        f"(its parameters: {', '.join(params)})"
    )


def update_parameters(pv: Any, values: Mapping[str, Any], *, new_keys: bool) -> None:
    """`pv.update(values)`; with `new_keys=False` every key must already be in `pv`."""
    keyword = _update_keyword(type(pv).update)
    # both keywords mean "every key must exist" when true
    pv.update(dict(values), **{keyword: not new_keys})
