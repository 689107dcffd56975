"""CAN frame sources: one small protocol, and what its implementations share.

A source iterates `(timestamp_s, can.Message)` pairs, `close()`s (also from another thread,
which ends the iteration), gives its health `counters()`, and is a context manager.
python-can does every bus and file format: `BusSource` (`bus_source`) opens any
python-can interface; `LogSource` (`log_source`) reads any format python-can's
`LogReader` knows. Neither source ends because the data is bad (see each).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from types import TracebackType
from typing import Any, Protocol, Self

import can

Frame = tuple[float, can.Message]


class SourceError(RuntimeError):
    """A source cannot work at all (bad interface name, unreadable file); names what."""


class CanSource(Protocol):
    def __iter__(self) -> Iterator[Frame]: ...
    def close(self) -> None: ...
    def counters(self) -> dict[str, Any]: ...
    def __enter__(self) -> Self: ...
    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...


class Closable:
    """Context manager and a close flag that also interrupts waits."""

    def __init__(self) -> None:
        self._closed = threading.Event()

    def close(self) -> None:
        self._closed.set()

    @property
    def closed(self) -> bool:
        return self._closed.is_set()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
