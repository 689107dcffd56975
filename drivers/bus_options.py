"""Which keys python-can's `can.Bus` takes for an interface, so a config can refuse a typo.

python-can passes unknown keyword arguments through `**kwargs` and ignores them, so a
`chanel: vcan0` under `can:` would silently open the default channel. The keys a config
may set are: python-can's own bus settings (bit rate, CAN FD, bit timing; see
`can.util._create_bus_config`), the parameters of `BusABC`, and the parameters of the
chosen interface's bus class, read from its signature.
"""

from __future__ import annotations

import importlib
import inspect
from functools import cache

import can
from can.typechecking import BitTimingDict, BitTimingFdDict

# python-can turns these into its bus configuration for every interface
GENERIC = frozenset(
    {"bitrate", "data_bitrate", "fd", "timing", "state", "auto_reset", "port",
     *BitTimingDict.__annotations__, *BitTimingFdDict.__annotations__}
)  # fmt: skip
# set by packtherm itself, never by a config
RESERVED = frozenset({"interface", "channel", "can_filters"})


def _parameters(cls: type) -> set[str]:
    try:
        params = inspect.signature(cls).parameters.values()  # the constructor's
    except (TypeError, ValueError):
        return set()
    kinds = (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)
    return {p.name for p in params if p.kind not in kinds and p.name != "self"}


@cache
def bus_option_names(interface: str) -> frozenset[str]:
    """The keys `can.Bus(interface=...)` uses besides interface and channel.

    An interface whose module cannot be imported here (its vendor library is missing)
    gets python-can's generic keys; opening it will say what is missing."""
    names = set(GENERIC) | _parameters(can.BusABC)
    backend = can.interfaces.BACKENDS.get(interface)
    if backend is not None:
        module_name, class_name = backend
        try:
            cls = getattr(importlib.import_module(module_name), class_name)
        except Exception:  # an optional vendor library: ImportError, OSError, ...
            cls = None
        if cls is not None:
            names |= _parameters(cls)
    return frozenset(names - RESERVED)
