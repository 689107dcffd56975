"""A runner sink that passes every payload on (to the Zenoh publisher) and publishes its VSS
signals beside it (`vss_signals`), on Zenoh under the vehicle's VSS prefix and, with
`--kuksa`, to a KUKSA databroker. A VSS output that fails never stops the payloads."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

from .vss_signals import VssMapper


class Sink(Protocol):
    def put(self, kind: str, payload: dict[str, Any]) -> bool: ...


class VssOutput(Protocol):
    def publish(self, values: dict[str, Any]) -> None: ...


class VssSink:
    """`put` to `inner`, then the payload's VSS values to each output."""

    def __init__(self, inner: Sink, outputs: Sequence[VssOutput]) -> None:
        self.inner = inner
        self.outputs = list(outputs)
        self.mapper = VssMapper()

    def counters(self) -> dict[str, Any]:
        """The inner sink's health view, if it has one (the Zenoh publisher's)."""
        inner = getattr(self.inner, "counters", None)
        return inner() if callable(inner) else {}

    def put(self, kind: str, payload: dict[str, Any]) -> bool:
        ok = self.inner.put(kind, payload)
        values = self.mapper.values(kind, payload)
        if values:
            for out in self.outputs:
                out.publish(values)
        return ok
