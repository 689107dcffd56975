"""Subscribers in a process of their own, as a depot's or a controller's would be: `fan_out`
(tests/bus_load.py) measures the service's tick without their callbacks sharing its
interpreter.

    python tests/subscriber_host.py ENDPOINT N

Opens N forecast subscribers connected to ENDPOINT and prints `ready` once they have had a
second to declare their interest; then, on stdin, `late` opens one more and `report`
prints one JSON line {"got": [[tick, ...] per subscriber, the late one last], "missed": n}
and exits.
"""

from __future__ import annotations

import json
import sys
import time

from packtherm.drivers.zenoh_session import QUICK_RECONNECT, ZenohSettings
from packtherm.drivers.zenoh_subscriber import ZenohSubscriber


def main(endpoint: str, n: int) -> None:
    settings = ZenohSettings(connect=(endpoint,), default_listen=("tcp/127.0.0.1:0",),
                             extra=QUICK_RECONNECT)  # fmt: skip
    subs = [ZenohSubscriber(settings, kinds="forecast").open() for _ in range(n)]
    time.sleep(1.0)  # each is connected and has declared its interest
    print("ready", flush=True)
    for line in sys.stdin:
        if line.strip() == "late":
            subs.append(ZenohSubscriber(settings, kinds="forecast").open())
        elif line.strip() == "report":
            break
    time.sleep(1.5)  # what is on its way
    got = []
    for sub in subs:
        ticks = []
        while not sub.queue.empty():
            ticks.append(sub.queue.get().payload["tick"])
        got.append(ticks)
    print(json.dumps({"got": got, "missed": sum(s.missed for s in subs)}), flush=True)
    for sub in subs:
        sub.close()


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
