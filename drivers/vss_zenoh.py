"""Publish VSS signals on Zenoh the way Eclipse KUKSA's zenoh provider (kuksa-incubation,
zenoh-kuksa-provider) reads them: the key is the VSS path with its dots as slashes
(`Vehicle/Powertrain/TractionBattery/Temperature/Average`) under a prefix, the payload is
the value as text (`true`/`false`, `25.5`, a string as it is), and the attachment is
`currentValue` (a provider's own reading, which it forwards to the databroker). The
prefix is per vehicle (`vehicle/{vehicle_id}/vss` by default); an empty prefix gives the
provider's own keys (`Vehicle/**`) for a provider on the vehicle itself.

A put that fails is counted, never raised (as in `zenoh_publisher`).
"""

from __future__ import annotations

import logging
from typing import Any

log = logging.getLogger("packtherm.zenoh")

DEFAULT_PREFIX = "vehicle/{vehicle_id}/vss"
ATTACHMENT = b"currentValue"


def vss_text(value: Any) -> str:
    """A value as the provider writes and parses it (Rust's `to_string` and `parse`)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return value if isinstance(value, str) else repr(float(value))


def vss_key(prefix: str, path: str) -> str:
    """The zenoh key of a VSS path under `prefix` ('' for none)."""
    key = path.replace(".", "/")
    return f"{prefix.strip('/')}/{key}" if prefix.strip("/") else key


class VssZenohPublisher:
    """One zenoh publisher per VSS path, declared on first use, on a session it is lent."""

    def __init__(self, session: Any, prefix: str) -> None:
        self.session = session
        self.prefix = prefix
        self.failed = 0
        self._publishers: dict[str, Any] = {}

    def publish(self, values: dict[str, Any]) -> None:
        import zenoh

        for path, value in values.items():
            try:
                pub = self._publishers.get(path)
                if pub is None:
                    pub = self._publishers[path] = self.session.declare_publisher(
                        vss_key(self.prefix, path), encoding=zenoh.Encoding.TEXT_PLAIN
                    )
                pub.put(vss_text(value), attachment=ATTACHMENT)
            except Exception as exc:  # zenoh raises ZError; a closed session raises others
                self.failed += 1
                if self.failed == 1:
                    log.warning("zenoh VSS put on %s failed (%s); counting and going on", path, exc)

    def close(self) -> None:
        for pub in self._publishers.values():
            try:
                pub.undeclare()
            except Exception:  # already gone with a closed session
                log.debug("VSS publisher already closed")
        self._publishers.clear()
