"""`packtherm dashboard` in a real headless Chromium: a depot router, two vehicles replaying
different logs (one on tests/data/foreign.dbc and foreign.yaml, with an id full of HTML),
the dashboard connected to the router, and the test's own plain eclipse-zenoh subscriber
to know what the page must show. Asserted on the page: both rows, a history that started
before the dashboard did (the publishers' caches), live updates without a reload, the
numbers of the payloads the test received, rejected payloads counted, the vehicle that
stopped first stale while the other is live, the charts drawn. The screenshot is kept in
the test's tmp dir (and copied to $PACKTHERM_DASHBOARD_PNG when set: docs/dashboard.png).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from browser import chromium, require_browser
from can_synth import DEFAULT_CONFIG, FOREIGN_CONFIG, encode_drive, load, write_log
from service_helpers import cut_log, free_port

from packtherm.drivers.csv_log import read_drive_log
from packtherm.models.vehicle_inputs import VEHICLE_INPUTS
from packtherm.service.cli import main

pytestmark = pytest.mark.slow

PACKTHERM = [sys.executable, "-m", "packtherm.service.cli"]
BUS = "bus-A"
ODD = "coach.7_b"  # another vehicle's DBC and config
# a publisher that is not packtherm (whose ids are letters, digits, '-', '_', '.') may send
# any id that does not split the key: the page shows it as text, never as HTML
HOSTILE = 'x <img src=x onerror="window.pwned=1"> & "β"'


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> dict[str, Path]:
    """bus-A: the bundled log's terminus charge (it heats); the coach: another stretch of
    it, decoded and encoded again on the foreign DBC."""
    d = tmp_path_factory.mktemp("dashboard-logs")
    segment = cut_log(d / "segment.log", 400.0, 450.0)
    assert main(["decode", str(segment), "--config", str(DEFAULT_CONFIG), "--out",
                 str(d / "drive.csv")]) == 0  # fmt: skip
    table = read_drive_log(d / "drive.csv")
    config, db = load(FOREIGN_CONFIG)
    foreign = write_log(
        encode_drive(config, db, {k: table[k] for k in VEHICLE_INPUTS if k in table}),
        d / "coach.log",
    )
    return {BUS: cut_log(d / "bus.log", 1150.0, 1290.0), ODD: foreign}


class Heard:
    """The test's own subscriber: plain eclipse-zenoh, the latest payload of each kind."""

    def __init__(self, endpoint: str) -> None:
        import zenoh

        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
        conf.insert_json5("scouting/multicast/enabled", "false")
        self.session = zenoh.open(conf)
        self.latest: dict[tuple[str, str], dict[str, Any]] = {}
        self.lock = threading.Lock()
        self.sub = self.session.declare_subscriber("vehicle/*/bms/thermal/**", self._on)

    def _on(self, sample: Any) -> None:
        try:
            payload = json.loads(sample.payload.to_bytes())
            vehicle = payload["vehicle_id"]
        except (ValueError, KeyError, TypeError):
            return  # the test's own bad payloads
        kind = str(sample.key_expr).rsplit("/", 1)[-1]
        with self.lock:
            self.latest[(vehicle, kind)] = payload

    def get(self, vehicle: str, kind: str) -> dict[str, Any] | None:
        with self.lock:
            return self.latest.get((vehicle, kind))

    def tick(self, vehicle: str) -> int:
        f = self.get(vehicle, "forecast")
        return f["tick"] if f else 0

    def close(self) -> None:
        self.sub.undeclare()
        self.session.close()


def until(what: str, fn: Callable[[], Any], timeout: float = 30.0) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = fn()
        if got:
            return got
        time.sleep(0.2)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


def listening(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def rows(browser) -> dict[str, dict[str, str]]:
    """The table as the page shows it: vehicle -> field -> text (and the row's classes)."""
    script = """return [...document.querySelectorAll('#fleet tbody tr')].map(tr => {
        const r = {classes: tr.className};
        tr.querySelectorAll('td').forEach(td => { r[td.dataset.field] = td.textContent; });
        return [tr.dataset.vehicle, r]; });"""
    return dict(browser.execute_script(script))


def numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?", text)]


def close(shown: float, exact: float, digits: int) -> bool:
    return abs(shown - exact) <= 0.5 * 10**-digits + 1e-9


def check_row(row: dict[str, str], heard: Heard, vehicle: str) -> None:
    """The page's numbers are those of the last payloads the test received."""
    est, fc, adv = (heard.get(vehicle, k) for k in ("estimate", "forecast", "precool"))
    assert est and fc and adv, f"the test heard no payloads of {vehicle!r}"
    assert row["vehicle"] == vehicle
    temp, sigma = numbers(row["temp"])
    assert close(temp, est["temp_c"], 2) and close(sigma, est["temp_sigma_k"], 3), row
    scenario = next(s for s in fc["scenarios"] if s["scenario"] == adv["scenario"])
    assert close(numbers(row["t60"])[0], scenario["temps_c"][59], 2), row
    assert close(numbers(row["t120"])[0], scenario["temps_c"][119], 2), row
    peak, peak_in = numbers(row["peak"])
    assert close(peak, scenario["peak_c"], 2) and peak_in == scenario["peak_in_s"], row
    if adv["recommend"]:
        kw, *lead = numbers(row["precool"])
        assert row["precool"].startswith("COOL") and close(kw, adv["cooling_power_w"] / 1000, 1)
        assert lead == ([] if adv["lead_time_s"] is None else [adv["lead_time_s"]]), row
    else:
        assert row["precool"] == "no", row
    assert f"tick {est['tick']}" in row["heard"] and fc["tick"] == est["tick"], row


def service(log: Path, router: str, vehicle: str, *extra: str, env=None) -> subprocess.Popen:
    return subprocess.Popen(
        [*PACKTHERM, "run", "--log", str(log), "--vehicle-id", vehicle, "--no-state",
         "--listen", "tcp/127.0.0.1:0", "--connect", router, *extra],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        env={**os.environ, **(env or {})},
    )  # fmt: skip


def test_the_dashboard_in_headless_chromium(tmp_path, logs):
    require_browser()
    router_port, http_port = free_port(), free_port()
    router_ep = f"tcp/127.0.0.1:{router_port}"
    procs = [subprocess.Popen([*PACKTHERM, "router", "--listen", router_ep, "--seconds", "120"],
                              stderr=subprocess.PIPE, text=True)]  # fmt: skip
    heard = None
    try:
        until("the router", lambda: listening(router_port), 20)
        heard = Heard(router_ep)
        # bus-A: a pre-cool limit it crosses; the coach: the foreign DBC and config
        bus = service(logs[BUS], router_ep, BUS, "--speed", "6",
                      env={"PACKTHERM_PRECOOL_LIMIT_C": "25.6"})  # fmt: skip
        coach = service(logs[ODD], router_ep, ODD, "--speed", "3", "--config", str(FOREIGN_CONFIG))
        procs += [bus, coach]
        until("bus-A's 8th forecast", lambda: heard.tick(BUS) >= 8, 40)
        tick_before = heard.tick(BUS)  # the dashboard did not exist yet
        procs.append(subprocess.Popen(
            [*PACKTHERM, "dashboard", "-e", router_ep, "--http", f"127.0.0.1:{http_port}",
             "--stale-after", "5"], stderr=subprocess.PIPE, text=True))  # fmt: skip
        url = f"http://127.0.0.1:{http_port}/"
        until("the dashboard's HTTP port", lambda: listening(http_port), 30)
        with urllib.request.urlopen(url) as r:  # read-only, and the page loads nothing else
            assert "default-src 'self'" in r.headers["Content-Security-Policy"]
            page = r.read().decode()
        assert "http" not in page.replace(url, "") and "//" not in page
        heard.session.put("vehicle/bad-1/bms/thermal/estimate", b"not json {")
        heard.session.put(
            "vehicle/bad-2/bms/thermal/forecast", b'{"schema": "packtherm.forecast/1"}'
        )

        with chromium() as browser:
            browser.get(url)
            seen = until("both rows", lambda: (r := rows(browser)).keys() >= {BUS, ODD} and r)
            assert set(seen) == {BUS, ODD}, "a rejected payload made a row"
            caption = browser.execute_script(
                "return [...document.querySelectorAll('.card')].find(c => c.dataset.vehicle"
                " === arguments[0]).querySelector('.caption').textContent", BUS)  # fmt: skip
            first_tick = int(re.search(r"since tick (\d+)", caption).group(1))
            assert first_tick < tick_before, f"history starts at {first_tick}, not from the cache"
            shown = int(numbers(seen[BUS]["heard"].split("tick")[1])[0])
            until("a live update", lambda: f"tick {shown}" not in rows(browser)[BUS]["heard"], 10)
            status = until("the rejected count",
                           lambda: "2 payloads rejected" in (s := browser.find_element(
                               "id", "status").text) and s)  # fmt: skip
            assert "2 vehicles" in status
            estimate = {**heard.get(BUS, "estimate"), "vehicle_id": HOSTILE}
            heard.session.put(f"vehicle/{HOSTILE}/bms/thermal/estimate", json.dumps(estimate))
            until("the hostile id's row", lambda: HOSTILE in rows(browser), 10)
            assert rows(browser)[HOSTILE]["vehicle"] == HOSTILE
            assert (
                browser.execute_script("return document.images.length + (window.pwned || 0)") == 0
            )

            coach.wait(timeout=60)
            until("the coach turning stale", lambda: "stale" in rows(browser)[ODD]["classes"], 10)
            now = rows(browser)
            assert bus.poll() is None and "stale" not in now[BUS]["classes"], now[BUS]
            assert next(iter(now)) == BUS and set(now) == {BUS, ODD, HOSTILE}  # live first
            shot = tmp_path / "dashboard.png"
            browser.save_screenshot(str(shot))
            print(f"dashboard screenshot: {shot}")
            if target := os.environ.get("PACKTHERM_DASHBOARD_PNG"):
                shutil.copyfile(shot, target)
            check_row(now[ODD], heard, ODD)

            bus.wait(timeout=60)
            until("bus-A turning stale", lambda: "stale" in rows(browser)[BUS]["classes"], 10)
            time.sleep(1.5)  # one more update: the last payloads have reached the page
            final = rows(browser)
            for vehicle in (BUS, ODD):
                check_row(final[vehicle], heard, vehicle)
                assert "STALE" in final[vehicle]["heard"]
            drawn = browser.execute_script(DRAWN)
            assert drawn[BUS]["points"] >= 60 and drawn[ODD]["points"] >= 20, drawn
            for vehicle, d in drawn.items():
                if vehicle == HOSTILE:  # one estimate, no forecast
                    continue
                assert d["estimate_pixels"] > 100 and d["forecast_pixels"] > 50, (vehicle, d)
    finally:
        if heard is not None:
            heard.close()
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
            p.communicate(timeout=30)


# per chart: the points it says it drew, and pixels in the estimate's colour and in that of
# the forecast drawn last ('recent', on top of 'heat-average' where the two agree)
DRAWN = """
const out = {};
for (const card of document.querySelectorAll('.card')) {
  const canvas = card.querySelector('canvas');
  const px = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height).data;
  let estimate = 0, forecast = 0;
  for (let i = 0; i < px.length; i += 4) {
    const [r, g, b, a] = [px[i], px[i + 1], px[i + 2], px[i + 3]];
    if (a > 200 && Math.abs(r - 0x1c) < 24 && Math.abs(g - 0x5f) < 24 && Math.abs(b - 0xb8) < 24) estimate++;
    if (a > 200 && Math.abs(r - 0xe8) < 24 && Math.abs(g - 0x59) < 24 && Math.abs(b - 0x0c) < 24) forecast++;
  }
  out[card.dataset.vehicle] = {points: Number(canvas.dataset.drawnPoints),
                               estimate_pixels: estimate, forecast_pixels: forecast};
}
return out;
"""
