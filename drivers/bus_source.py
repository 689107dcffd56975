"""Frames from a live python-can bus, which may go away and come back.

`BusSource` opens any python-can interface (kwargs passed through, `can_filters` for the
mapped IDs so SocketCAN drops the rest in the kernel). A bus that goes away is logged once
per episode and reading resumes when it returns: an interface set down keeps its socket
(SocketCAN reports ENETDOWN once and delivers again when it is up, so nothing is lost;
checked on a real kernel in the vcan VM), a device that vanished is reopened with capped
exponential backoff, a bus-off (error frame) is logged and left to the kernel's
`restart-ms`.
"""

from __future__ import annotations

import errno
import logging
import math
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import can

from .can_source import Closable, Frame, SourceError

log = logging.getLogger("packtherm.can")

CAN_ERR_BUSOFF = 0x40  # linux/can/error.h: error class "bus off"


@dataclass
class Backoff:
    """Capped exponential retry delays: initial_s, initial_s * factor, ..., max_s."""

    initial_s: float = 0.1
    factor: float = 2.0
    max_s: float = 2.0  # frames sent while we wait are lost: keep it near stale_after_s

    def delays(self) -> Iterator[float]:
        d = self.initial_s
        while True:
            yield d
            d = min(d * self.factor, self.max_s)


def _errno(exc: BaseException) -> int | None:
    """The OS error number behind a python-can or OS error, if any."""
    code = getattr(exc, "error_code", None)  # can.CanError
    return code if code is not None else getattr(exc, "errno", None)


class BusSource(Closable):
    """Frames from a live python-can bus; survives the bus going away and coming back.

    Configuration mistakes (unknown interface, a kernel without CAN, bad kwargs) raise
    `SourceError` here at once; a bus that is merely absent now is retried while iterating.
    `idle_stop_s` ends the iteration once frames have come and then none for that long
    (a replay is over); by default it runs until `close()`.
    """

    def __init__(
        self,
        interface: str,
        channel: str | None,
        can_filters: list[dict[str, Any]] | None = None,
        poll_s: float = 0.2,
        idle_stop_s: float | None = None,
        backoff: Backoff | None = None,
        bus_factory: Callable[..., can.BusABC] = can.Bus,
        wait: Callable[[float], object] | None = None,
        **bus_kwargs: Any,
    ) -> None:
        super().__init__()
        self.interface = interface
        self.channel = channel
        self._kwargs = dict(bus_kwargs, can_filters=can_filters)
        self._poll_s = poll_s
        self._idle_polls = None if idle_stop_s is None else max(1, math.ceil(idle_stop_s / poll_s))
        self._backoff = backoff or Backoff()
        self._factory = bus_factory
        self._wait = wait or self._closed.wait
        self._lock = threading.Lock()
        self.episodes = 0  # times the bus went away (error on open/recv, or bus-off)
        self.reconnects = 0  # times frames came again after it went away
        self._bus: can.BusABC | None = None
        self._down_since: float | None = None
        self._busoff = False
        try:
            self._bus = self._open()
        except (can.CanError, OSError) as exc:
            self._went_away(exc)

    def _open(self) -> can.BusABC:
        try:
            return self._factory(interface=self.interface, channel=self.channel, **self._kwargs)
        except can.CanInterfaceNotImplementedError as exc:
            raise SourceError(f"CAN interface {self.interface!r}: {exc}") from None
        except OSError as exc:
            if exc.errno == errno.EAFNOSUPPORT:
                raise SourceError(
                    f"CAN interface {self.interface!r}: this kernel has no CAN support ({exc})"
                ) from None
            raise
        except (TypeError, ValueError) as exc:
            raise SourceError(f"CAN interface {self.interface!r}: bad option ({exc})") from None

    def _went_away(self, exc: BaseException, reopen: bool = True) -> None:
        if self._down_since is None:
            self._down_since = time.monotonic()
            self.episodes += 1
            log.warning(
                "CAN %s %s unavailable (%s); %s",
                self.interface,
                self.channel,
                exc,
                "reopening with backoff" if reopen else "waiting for it on the same socket",
            )
        else:
            log.debug("CAN %s %s still unavailable (%s)", self.interface, self.channel, exc)
        if reopen:
            self._shutdown_bus()

    def _came_back(self) -> None:
        if self._down_since is not None:
            self.reconnects += 1
            log.warning(
                "CAN %s %s back after %.1f s, reading again",
                self.interface,
                self.channel,
                time.monotonic() - self._down_since,
            )
            self._down_since = None

    def _shutdown_bus(self) -> None:
        with self._lock:
            bus, self._bus = self._bus, None
        if bus is not None:
            try:
                bus.shutdown()
            except Exception as exc:  # a bus already gone may fail to shut down in any way
                log.debug("CAN shutdown failed: %s", exc)

    def __iter__(self) -> Iterator[Frame]:
        delays = self._backoff.delays()
        resumed = failed = False
        quiet = None  # empty polls since the last frame (None: no frame yet)
        try:
            while not self.closed:
                bus = self._bus
                if bus is None:
                    self._wait(next(delays))
                    if self.closed:
                        return
                    try:
                        bus = self._open()
                    except (can.CanError, OSError) as exc:
                        self._went_away(exc)
                        continue
                    with self._lock:
                        self._bus = bus
                    resumed = True  # said once it delivers: a down interface opens but is mute
                try:
                    msg = bus.recv(self._poll_s)
                except (can.CanError, OSError, ValueError) as exc:
                    if self.closed:
                        return
                    # An interface set down reports ENETDOWN once on its sockets, which stay
                    # bound and deliver again when it is up: keep the socket (nothing lost).
                    # Anything else, or a second error in a row, means reopen.
                    keep = _errno(exc) == errno.ENETDOWN and not failed
                    self._went_away(exc, reopen=not keep)
                    failed = resumed = True
                    continue
                failed = False
                if msg is None:
                    if quiet is not None:
                        quiet += 1
                        if quiet == self._idle_polls:
                            return
                    continue
                quiet = 0
                if resumed:
                    self._came_back()
                    delays = self._backoff.delays()
                    resumed = False
                if msg.is_error_frame:
                    self._error_frame(msg)
                elif self._busoff:
                    self._busoff = False
                    log.warning(
                        "CAN %s %s receiving again after bus-off", self.interface, self.channel
                    )
                yield (msg.timestamp or time.time()), msg
        finally:
            self._shutdown_bus()

    @property
    def connected(self) -> bool:
        """The bus is open now (it may still be retrying after going away)."""
        return self._bus is not None

    def counters(self) -> dict[str, Any]:
        """Health view: episodes the bus went away, reconnections, whether it is open."""
        return {"bus_episodes": self.episodes, "bus_reconnects": self.reconnects,
                "bus_connected": self.connected}  # fmt: skip

    def _error_frame(self, msg: can.Message) -> None:
        if msg.arbitration_id & CAN_ERR_BUSOFF and not self._busoff:
            self._busoff = True
            self.episodes += 1
            log.warning(
                "CAN %s %s bus-off (the kernel restarts it if restart-ms is set)",
                self.interface,
                self.channel,
            )

    def close(self) -> None:
        super().close()
        self._shutdown_bus()
