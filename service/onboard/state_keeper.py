"""The runner's state file: locked while in use, looked for on start, saved every few seconds.

`find()` takes the vehicle's lock, reads its file and checks it was saved for this cell
and model file (by their SHA-256); what it finds waits in `resume` for the first tick
(`packtherm.service.onboard.resume`). `save()` writes atomically (`state_store.save`); a
save that fails (a full disk, a read-only directory) is counted, said once per episode,
and the service goes on: the last good file stays as it was. Health shows the counts,
the last error and whether the latest save worked.
"""

from __future__ import annotations

import logging
import math
import time
from pathlib import Path
from typing import Any

from packtherm.service.onboard import state_store
from packtherm.service.onboard.resume import Resume

log = logging.getLogger("packtherm.service")


class StateKeeper:
    """Lock, find, save and count for one vehicle's state file."""

    def __init__(
        self,
        directory: Path,
        vehicle_id: str,
        hashes: dict[str, str],  # "cell_sha256", "model_sha256" of this run's files
        max_age_s: float,
        save_every_s: float,
        enabled: bool = True,
    ) -> None:
        self.path = state_store.state_path(directory, vehicle_id)
        self.vehicle_id = vehicle_id
        self.hashes = dict(hashes)
        self.save_every_s = save_every_s
        self.enabled = enabled
        self.resume = Resume(None, "not looked for", max_age_s)
        self.saves = 0
        self.failures = 0  # saves that failed, in all
        self.failing = 0  # in a row, now
        self.last_error: str | None = None
        self._lock = state_store.StateLock(self.path)
        self._last = -math.inf

    def find(self) -> str:
        """Lock the state and look for one to resume; what was found, for the start line."""
        busy = self._lock.acquire()
        if busy is not None:
            self.enabled = False  # the other process's state: neither resumed nor written
            self.resume = Resume(None, f"{busy}: neither resumed nor saved", self.resume.max_age_s)
            return self.resume.reason
        loaded = state_store.load(self.path, self.vehicle_id)
        state, reason = loaded.state, loaded.reason
        if state is not None:
            for key, what in (("cell_sha256", "cell"), ("model_sha256", "model")):
                if state.get(key) != self.hashes[key]:
                    saved = str(state.get(key))[:12]
                    reason = (
                        f"not resumed: saved for another {what} file (sha256 {saved}..., "
                        f"this run's {self.hashes[key][:12]}...)"
                    )
                    state = None
                    break
        if state is not None:
            reason = (
                f"found, saved at tick {state.get('pipeline', {}).get('tick', '?')}; resumed at "
                "the first tick if that comes after it"
            )
        self.resume = Resume(state, reason, self.resume.max_age_s)
        return reason

    def due(self, force: bool = False) -> bool:
        """A save is due now (`save_every_s` since the last, or `force`), and enabled."""
        return self.enabled and (force or time.monotonic() - self._last >= self.save_every_s)

    def save(self, state: dict[str, Any]) -> None:
        """Save `state` now; a failure is counted and said, never raised."""
        self._last = time.monotonic()
        try:
            state_store.save(self.path, {**self.hashes, **state}, self.vehicle_id)
        except (OSError, ValueError) as exc:
            self.failures += 1
            self.failing += 1
            self.last_error = getattr(exc, "strerror", None) or str(exc)
            if self.failing == 1:
                log.warning(
                    "cannot save the state to %s (%s); going on, the last good state is kept",
                    self.path,
                    self.last_error,
                )
            return
        self.saves += 1
        if self.failing:
            log.warning("state saved again to %s after %d failed saves", self.path, self.failing)
            self.failing = 0

    def close(self) -> None:
        self._lock.release()

    def counters(self) -> dict[str, Any]:
        """Health view of the state file."""
        return {
            "file": str(self.path),
            "resumed": self.resume.reason,
            "saves": self.saves,
            "save_failures": self.failures,
            "saving": self.enabled and self.failing == 0,
            "last_save_error": self.last_error,
        }
