"""A publisher that restarts before its depot subscriber has reconnected loses none of its
first samples there. Without the wait for a matching subscriber at open, zenoh 1.10's
AdvancedSubscriber took the first live sample of the new publisher and dropped the older
ones its history reply brought, counting none missed: with MATCH_WAIT_S = 0, 2 of 10,
4 of 12 and 2 of 8 restarts lost 1-4 samples here.
"""

from __future__ import annotations

import json
import queue
import subprocess
import sys

from kill_harness import SUBSCRIBER_CONF
from service_helpers import free_port

from packtherm.drivers.zenoh_session import ZenohSettings
from packtherm.drivers.zenoh_subscriber import ZenohSubscriber

RESTARTS = 8
BURST = 20  # a restart's backlog
# one life of a service: a fresh process listening where the depot connects to
LIFE = """
import json, sys, time
from packtherm.drivers.zenoh_publisher import ZenohPublisher
from packtherm.drivers.zenoh_session import ZenohSettings
endpoint, first, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
with ZenohPublisher(ZenohSettings(listen=(endpoint,)), "bus-r", ("forecast",)) as pub:
    sent = []
    for t in range(first, first + n):  # a backlog's ticks, 10 ms apart
        sent.append(pub.put("forecast", {"tick": t}))
        time.sleep(0.01)
    time.sleep(1.0)  # the depot's history query may still be on its way
print(json.dumps({"matched": pub.matched_at_open, "sent": all(sent)}))
"""


def _depot_config(tmp_path, endpoint: str):
    conf = tmp_path / "depot.json5"
    conf.write_text(SUBSCRIBER_CONF % endpoint)  # reconnects every 100-300 ms
    return conf


def test_restarts_lose_none_of_their_first_samples_at_a_reconnecting_depot(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    depot = ZenohSubscriber(ZenohSettings(config_file=_depot_config(tmp_path, endpoint)),
                            kinds="forecast")  # fmt: skip
    with depot:
        lost, matched = {}, []
        for life in range(RESTARTS):
            ticks = range(life * 100, life * 100 + BURST)
            out = subprocess.run([sys.executable, "-c", LIFE, endpoint, str(ticks[0]), str(BURST)],
                                 capture_output=True, text=True, timeout=60, check=True)  # fmt: skip
            result = json.loads(out.stdout)
            assert result["sent"], out.stderr
            matched.append(result["matched"])
            got = set()
            try:
                while len(got) < BURST:
                    got.add(depot.queue.get(timeout=1.0).payload["tick"])
            except queue.Empty:
                pass
            if missing := sorted(set(ticks) - got):
                lost[life] = missing
    assert lost == {}, f"restarts lost their first samples at the depot: {lost}"
    assert matched == [True] * RESTARTS, "the depot was not matched before the first put"
    assert depot.missed == 0
