"""Provide VSS signals to an Eclipse KUKSA databroker (kuksa.val.v2 `PublishValue`) with
the `kuksa-client` package (the `kuksa` extra). Each value goes with its VSS datatype, so
no metadata round trip is needed; the signals must exist in the databroker's VSS tree
(VSS 6.0 plus deploy/vss/packtherm.vspec, e.g. `--vss` with the exported JSON). A
databroker that is down or refuses a value is counted and logged once, never raised:
the vehicle's loop goes on.
"""

from __future__ import annotations

import logging
from typing import Any

log = logging.getLogger("packtherm.kuksa")


class KuksaPublisher:
    """A kuksa-client `VSSClient` to HOST:PORT (insecure channel; TLS is the client's own
    configuration) that publishes {VSS path: value} with the given VSS datatypes."""

    def __init__(self, host: str, port: int, datatypes: dict[str, str], timeout_s: float = 1.0):
        self.host, self.port = host, port
        self.datatypes = datatypes
        self.timeout_s = timeout_s
        self.sent = 0
        self.failed = 0
        self._client: Any = None

    def open(self) -> KuksaPublisher:
        from kuksa_client.grpc import VSSClient

        self._client = VSSClient(self.host, self.port, ensure_startup_connection=False)
        self._client.connect()
        return self

    def publish(self, values: dict[str, Any]) -> None:
        from kuksa_client.grpc import DataEntry, Datapoint, DataType, EntryUpdate, Field, Metadata

        updates = [
            EntryUpdate(
                DataEntry(path, value=Datapoint(value),
                          metadata=Metadata(data_type=DataType[self.datatypes[path].upper()])),
                (Field.VALUE,),
            )
            for path, value in values.items()
        ]  # fmt: skip
        try:
            self._client.set(updates=updates, try_v2=True, timeout=self.timeout_s)
        except Exception as exc:  # VSSClientError, or grpc's for a broker that is down
            self.failed += 1
            if self.failed == 1:
                log.warning("KUKSA databroker %s:%d: %s; counting and going on", self.host,
                            self.port, str(exc).splitlines()[0][:200])  # fmt: skip
            return
        self.sent += len(updates)

    def close(self) -> None:
        if self._client is not None:
            self._client.disconnect()
            self._client = None
