"""Frames from a CAN log file in any format python-can reads, chosen by its suffix.

`LogSource` reads as fast as possible or paced by the timestamps (optionally x N). A log
entry python-can cannot parse is counted (`unreadable`) and reading goes on with the next;
a log file that holds no readable frame at all, or is not of its suffix's format (a drive
or HPPC CSV among them), is a `SourceError` naming the file, raised when the source is
made.
"""

from __future__ import annotations

import gzip
import io
import logging
import math
import struct
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Self

import can

from .can_source import Closable, Frame, SourceError
from .csv_log import csv_format_of

log = logging.getLogger("packtherm.can")

# Readers that continue with the next entry when iterated again after a parse error.
RESUMABLE_READERS = (can.CanutilsLogReader,)


def _describe(exc: BaseException) -> str:
    """An exception as one line for a user: its type and message."""
    if isinstance(exc, struct.error):  # a binary reader ran out of bytes
        return "the file ends early: truncated, or not of this format"
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _nonblank_lines(path: Path) -> tuple[int, tuple[int, str] | None]:
    """Non-blank lines of a (possibly gzipped) text file, and the first one's number and text."""
    opener = gzip.open if path.suffix.lower() == ".gz" else open
    count, first = 0, None
    try:
        with opener(path, "rt", errors="replace") as f:
            for number, line in enumerate(f, start=1):
                if line.strip():
                    count += 1
                    if first is None:
                        first = (number, line)
    except (OSError, EOFError):
        pass
    return count, first


class _CountedLines:
    """A text log's lines as python-can's reader takes them, with the number and text of the
    last one (the line a parse error is about)."""

    def __init__(self, file: io.TextIOWrapper) -> None:
        self._file = file
        self._next = file.__next__
        self.number = 0
        self.text = ""

    def __iter__(self) -> Self:
        return self  # iterating again after a parse error carries on with the next line

    def __next__(self) -> str:
        self.text = line = self._next()
        self.number += 1
        return line

    def close(self) -> None:
        self._file.close()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._file, name)


MF4_HINT = (
    "reading MF4 logs needs python-can's optional asammdf package "
    "(pip install 'packtherm[mf4]', or convert the log to .blf or .asc)"
)


SHOWN_CHARS = 40  # of an unreadable line, in messages


def _shown(text: str) -> str:
    """A line of a log for a message: quoted, cut short, non-printable characters as '?'."""
    text = text.rstrip("\r\n")
    cut = text[:SHOWN_CHARS]
    cut = "".join(c if c.isprintable() and c != "\ufffd" else "?" for c in cut)
    return repr(cut + ("..." if len(text) > SHOWN_CHARS else ""))


def _refuse_time_series_csv(path: Path) -> None:
    """A drive or HPPC log handed over as a CAN log: say what it is and who reads it
    (python-can's CSV reader would fail on its first row with an unpacking error)."""
    if ".csv" not in [s.lower() for s in path.suffixes[-2:]]:
        return
    found = csv_format_of(path)
    if found is not None:
        kind, readers = found
        raise SourceError(
            f"{path}: a {kind} CSV, not a CAN log (CAN logs: candump .log, .asc, .blf, .trc, "
            f"python-can's .csv; a {kind} is read by {readers})"
        )


class LogSource(Closable):
    """Frames from a CAN log file in any format python-can reads (chosen by its suffix).

    `speed=None` reads as fast as possible; `speed=N` paces frames by their timestamps at
    N times real time, shortening silent gaps to `max_gap_s` as `can.MessageSync` does.
    `repeat=True` starts over at the end (for `replay --loop`).

    Construction reads up to the first frame, so a file that is not a CAN log of its
    suffix's format, or holds no readable frame at all, raises `SourceError` at once with
    one line naming the file and what is wrong (for a text log: how many lines could not
    be read, and the first one's number and text). Unreadable entries of a file that does
    hold frames are counted (`unreadable`, `first_unreadable`), skipped, and logged once
    when the file has been read (unless `warn_unreadable=False`: the caller reports them).
    """

    def __init__(
        self,
        path: str | Path,
        speed: float | None = None,
        repeat: bool = False,
        max_gap_s: float = 60.0,
        max_consecutive_errors: int = 100_000,
        warn_unreadable: bool = True,
    ) -> None:
        super().__init__()
        if speed is not None and not speed > 0:
            raise SourceError(f"replay speed must be > 0, got {speed!r}")
        self.path = Path(path)
        self._warn = warn_unreadable
        self._speed = speed
        self._repeat = repeat
        self._max_gap_s = max_gap_s
        self._max_errors = max_consecutive_errors
        self.unreadable = 0  # log entries python-can could not parse
        self.first_unreadable: str | None = None  # where and what: "at line 3: '...'"
        self.frames_read = 0
        self._lines: _CountedLines | None = None
        _refuse_time_series_csv(self.path)
        self._open()
        # fail now, not when iterating, if the file holds no readable frame
        self._pending = self._frames()
        try:
            self._first: Frame | None = next(self._pending)
        except StopIteration:
            self._stop_reader()
            raise SourceError(self._nothing_read()) from None

    def _open(self) -> Any:
        try:
            self._reader = can.LogReader(str(self.path))
        except FileNotFoundError:
            raise SourceError(f"{self.path}: no such file") from None
        except NotImplementedError as exc:  # python-can: MF4 without asammdf
            hint = MF4_HINT if "asammdf" in str(exc) else str(exc)
            raise SourceError(f"{self.path}: {hint}") from None
        except OSError as exc:
            raise SourceError(f"{self.path}: cannot read ({exc.strerror or exc})") from None
        except (ValueError, ImportError) as exc:  # unknown suffix, optional format package
            raise SourceError(f"{self.path}: {exc}") from None
        except Exception as exc:  # parser-specific: BLFParseError, struct.error, ...
            raise SourceError(
                f"{self.path}: not a readable {self._format()} CAN log ({_describe(exc)})"
            ) from None
        text = getattr(self._reader, "file", None)
        self._lines = None
        if isinstance(text, io.TextIOWrapper):
            # a corrupt byte then spoils its line only, not the decoder's whole chunk
            text.reconfigure(errors="replace")
            self._lines = _CountedLines(text)
            self._reader.file = self._lines  # type: ignore[attr-defined]  # a text reader's
        return self._reader

    def _stop_reader(self) -> None:
        try:
            self._reader.stop()
        except Exception as exc:  # some readers (MF4) fail when stopped twice
            log.debug("%s: stopping the reader: %s", self.path, exc)

    def _format(self) -> str:
        suffixes = [s.lower() for s in self.path.suffixes[-2:]]
        if suffixes and suffixes[-1] == ".gz":
            suffixes = [*suffixes[:-1], "(gzip)"]
        return " ".join(s.lstrip(".") for s in suffixes[-2:]) or "(no suffix)"

    def __iter__(self) -> Iterator[Frame]:
        try:
            first = True
            while True:
                frames = self._first_pass() if first else self._frames()
                first = False
                yield from (frames if self._speed is None else self._paced(frames))
                if not self._repeat or self.closed:
                    return
                self._open()
        finally:
            self._stop_reader()

    def _first_pass(self) -> Iterator[Frame]:
        if self._first is not None:
            frame, self._first = self._first, None
            yield frame
            yield from self._pending

    def counters(self) -> dict[str, Any]:
        """Health view: entries of the log that could not be read, and the first."""
        return {"unreadable_log_entries": self.unreadable,
                "first_unreadable_log_entry": self.first_unreadable}  # fmt: skip

    def close(self) -> None:
        """Stop reading (also from another thread: the reader's file is closed under it)."""
        super().close()
        self._stop_reader()

    def _frames(self) -> Iterator[Frame]:
        """The reader's frames; an entry it cannot parse is counted and skipped.

        python-can's candump reader is a generator over an open text file, so after it
        raises on a line, iterating the same reader again carries on with the next line.
        The other readers re-read a header (or restart) when iterated again, so for them
        a parse error ends the file (counted and logged); so does a broken compressed
        stream.
        """
        resumable = isinstance(self._reader, RESUMABLE_READERS)
        errors = 0  # in a row
        pass_unreadable = self.unreadable
        read = 0
        try:
            while not self.closed:
                n = 0
                try:
                    for msg in self._reader:
                        n += 1
                        yield msg.timestamp, msg
                    return
                except Exception as exc:  # python-can readers raise many types for bad input
                    if self.closed:
                        return
                    self.unreadable += 1
                    per_line = resumable and not isinstance(exc, OSError | EOFError)
                    if self.first_unreadable is None:
                        self.first_unreadable = self._where(exc, per_line)
                    errors = errors + 1 if n == 0 else 1
                    if not per_line:
                        return
                    if errors >= self._max_errors:
                        log.error("%s: %d unreadable entries in a row; stopping", self.path, errors)
                        return
                finally:
                    self.frames_read += n
                    read += n
        finally:
            skipped = self.unreadable - pass_unreadable
            if (
                self._warn and read and skipped and pass_unreadable == 0
            ):  # said once, for the first pass
                log.warning(
                    "%s: %d unreadable %s skipped (first %s)",
                    self.path,
                    skipped,
                    "line(s)" if self._lines is not None else "entries",
                    self.first_unreadable,
                )

    def _where(self, exc: BaseException, line: bool) -> str:
        if line and self._lines is not None and self._lines.number:
            return f"at line {self._lines.number}: {_shown(self._lines.text)}"
        return _describe(exc)

    def _nothing_read(self) -> str:
        """What to say about a file that gave no frame at all."""
        head = f"no CAN frames could be read from {self.path}"
        if self._lines is None:
            detail = f"unreadable: {self.first_unreadable}" if self.unreadable else "no frames"
            return f"{head} ({detail})"
        if self.unreadable and (self.first_unreadable or "").startswith("at line"):
            n = self.unreadable
            return f"{head} ({n} unreadable line{'s' * (n != 1)}; first {self.first_unreadable})"
        if self.unreadable:
            return f"{head} (unreadable: {self.first_unreadable})"
        # a reader that skips what it does not recognise (ASC): every non-blank line
        count, first = _nonblank_lines(self.path)
        if not count:
            return f"{head} (the file is empty)"
        assert first is not None
        s = "s" * (count != 1)
        return f"{head} ({count} unreadable line{s}; first at line {first[0]}: {_shown(first[1])})"

    def _paced(self, frames: Iterator[Frame]) -> Iterator[Frame]:
        speed = self._speed
        assert speed is not None  # paced only at a speed
        start = time.perf_counter()
        t0: float | None = None
        prev = 0.0
        skipped = 0.0
        for ts, msg in frames:
            if not math.isfinite(ts):  # garbage time: pass it on, do not pace by it
                yield ts, msg
                continue
            if t0 is None:
                t0 = prev = ts
            gap = ts - prev
            if gap > self._max_gap_s:
                skipped += gap - self._max_gap_s
            prev = max(prev, ts)
            due = start + (ts - t0 - skipped) / speed
            delay = due - time.perf_counter()
            if delay > 0 and self._closed.wait(delay):
                return
            yield ts, msg
