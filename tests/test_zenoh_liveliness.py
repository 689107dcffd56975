"""The subscriber follows liveliness tokens by events, not by polling: a token already up
is reported on joining, one that goes is reported gone, and a vehicle never seen stays
unknown (the dashboard marks a vehicle stale only when its token is seen to go).
"""

from __future__ import annotations

import time

from service_helpers import free_port

from packtherm.drivers.zenoh_publisher import alive_key
from packtherm.drivers.zenoh_session import ZenohSettings, open_session
from packtherm.drivers.zenoh_subscriber import ZenohSubscriber
from packtherm.service.dashboard.pump import alive_by_id


def _until(what: str, check, timeout_s: float = 10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if got := check():
            return got
        time.sleep(0.05)
    raise AssertionError(f"{what} not within {timeout_s} s")


def test_tokens_up_before_and_after_joining_and_one_that_goes():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    service = open_session(ZenohSettings(listen=(endpoint,)))
    try:
        early = service.liveliness().declare_token(alive_key("bus-early"))
        with ZenohSubscriber(
            ZenohSettings(connect=(endpoint,), listen=()), follow_liveliness=True
        ) as sub:
            _until("the token up before joining", lambda: alive_by_id(sub.liveliness()))
            late = service.liveliness().declare_token(alive_key("bus-late"))
            _until("the later token", lambda: "bus-late" in alive_by_id(sub.liveliness()))
            early.undeclare()
            seen = _until("the early token going",
                          lambda: (a := alive_by_id(sub.liveliness()))["bus-early"] is False and a)  # fmt: skip
            assert seen == {"bus-early": False, "bus-late": True}
            assert "bus-never" not in seen  # unknown, not gone
            late.undeclare()
    finally:
        service.close()
