"""The VSS signals: the overlay validated with COVESA's vss-tools, the mapping from the
payloads, the KUKSA zenoh provider's key and value convention from a real `packtherm
run`, and the KUKSA sink against a kuksa.val.v2 servicer built from kuksa-client's own
generated protocol (no databroker can run here: it is a Rust binary on no registry)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time
from concurrent import futures
from pathlib import Path

import pytest
from service_helpers import REPO, cut_log, free_port

from packtherm.drivers.vss_zenoh import vss_key, vss_text
from packtherm.service.onboard.vss_signals import BC, SIGNALS, TB, VssMapper, iso8601

STAND_IN = REPO / "tests" / "data" / "vss6"
OVERLAY = REPO / "deploy" / "vss" / "packtherm.vspec"
ISO = re.compile(r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ$")


def export(spec: Path, tmp_path: Path, overlay: bool = True) -> dict:
    """vss-tools' JSON export (--strict) of spec/VehicleSignalSpecification.vspec (+ overlay)."""
    vspec = Path(sys.executable).with_name("vspec")
    out = tmp_path / f"vss-{spec.name}-{overlay}.json"
    cmd = [str(vspec), "export", "json", "--strict", "-u", str(spec / "units.yaml"),
           "-q", str(spec / "quantities.yaml"), "-s", str(spec / "VehicleSignalSpecification.vspec"),
           *(["-l", str(OVERLAY)] if overlay else []), "-o", str(out)]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and out.is_file(), proc.stdout[-2000:] + proc.stderr[-2000:]
    return json.loads(out.read_text())


def leaves(tree: dict, prefix: str = "") -> dict[str, dict]:
    out = {}
    for name, node in tree.items():
        path = f"{prefix}.{name}" if prefix else name
        if node.get("type") == "branch":
            out.update(leaves(node.get("children", {}), path))
        else:
            out[path] = node
    return out


def check_spec(spec: Path, tmp_path: Path) -> None:
    with_overlay = leaves(export(spec, tmp_path))
    base = leaves(export(spec, tmp_path, overlay=False))
    for s in SIGNALS:
        node = with_overlay.get(s.path)
        assert node is not None, f"{s.path} is in neither VSS nor the overlay"
        assert node["datatype"] == s.datatype and node.get("unit", "") == s.unit, (s, node)
        assert (s.path not in base) == s.overlay, f"{s.path}: overlay={s.overlay} is wrong"
    modes = with_overlay[f"{BC}.RequestedMode"]["allowed"]
    assert "DRIVING_PREPARATION" in modes and "INACTIVE" in modes


def test_the_overlay_validates_on_the_vss6_stand_in(tmp_path):
    check_spec(STAND_IN, tmp_path)


def test_the_overlay_validates_on_the_vss6_release(tmp_path):
    spec = os.environ.get("PACKTHERM_VSS_SPEC")
    if not spec:
        pytest.skip("PACKTHERM_VSS_SPEC unset: VSS 6.0's spec/ folder is on no registry this "
                    "project reaches (checked PyPI, npm, Debian); the stand-in test ran instead")  # fmt: skip
    check_spec(Path(spec), tmp_path)


def test_the_docs_table_is_the_mapping():
    doc = (REPO / "docs" / "vss.md").read_text()
    for s in SIGNALS:
        assert f"`{s.path.removeprefix(TB + '.')}`" in doc, s.path


def advice(t: float, recommend: bool, lead: int | None = 40) -> dict:
    return {"timestamp_unix_s": t, "scenario": "recent", "recommend": recommend,
            "limit_c": 35.0, "lead_time_s": lead if recommend else None, "peak_in_s": 90,
            "cooling_power_w": 2500.0 if recommend else 0.0}  # fmt: skip


def test_the_advice_as_battery_conditioning():
    m = VssMapper()
    off = m.values("precool", advice(1000.0, False))
    assert off[f"{BC}.RequestedMode"] == "INACTIVE" and off[f"{BC}.IsActive"] is False
    assert f"{BC}.StartTime" not in off and off[f"{BC}.TargetTemperature"] == 35.0
    on = m.values("precool", advice(1001.0, True))
    later = m.values("precool", advice(1005.0, True, lead=30))
    assert later[f"{BC}.RequestedMode"] == "DRIVING_PREPARATION" and later[f"{BC}.IsOngoing"]
    assert on[f"{BC}.StartTime"] == later[f"{BC}.StartTime"] == iso8601(1001.0)
    assert later[f"{BC}.TargetTime"] == iso8601(1035.0) == "1970-01-01T00:17:15Z"
    above = m.values("precool", advice(1006.0, True, lead=None))  # already above: the peak
    assert above[f"{BC}.TargetTime"] == iso8601(1096.0)
    assert f"{BC}.StartTime" not in m.values("precool", advice(1007.0, False))


def test_the_estimate_and_forecast_signals():
    m = VssMapper()
    m.values("precool", {**advice(0.0, False), "scenario": "hold"})
    temps = [20.0 + k / 100 for k in range(120)]
    fc = {"timestamp_unix_s": 100.0, "scenarios": [
        {"scenario": "recent", "temps_c": [0.0] * 120, "peak_c": 0.0, "peak_in_s": 1},
        {"scenario": "hold", "temps_c": temps, "peak_c": temps[-1], "peak_in_s": 120}]}  # fmt: skip
    v = m.values("forecast", fc)
    assert v[f"{TB}.TemperatureForecast.In60s"] == temps[59]
    assert v[f"{TB}.TemperatureForecast.In120s"] == temps[119]
    assert v[f"{TB}.TemperatureForecast.PeakTime"] == iso8601(220.0)
    est = {"initialised": True, "temp_c": 31.5, "soc_pct": 60.2, "temp_sigma_k": 0.05,
           "r_scale": 1.1, "cooling_scale": None}  # fmt: skip
    e = m.values("estimate", est)
    assert e[f"{TB}.Temperature.Average"] == 31.5 and e[f"{TB}.StateOfCharge.Current"] == 60.2
    assert f"{TB}.ThermalModel.CoolingFactor" not in e  # unknown: not published
    assert m.values("estimate", {**est, "initialised": False}) == {}


def test_the_kuksa_zenoh_provider_convention():
    assert vss_key("vehicle/bus-1/vss", f"{TB}.Temperature.Average") == (
        "vehicle/bus-1/vss/Vehicle/Powertrain/TractionBattery/Temperature/Average"
    )
    assert (
        vss_key("", f"{BC}.IsActive")
        == "Vehicle/Powertrain/TractionBattery/BatteryConditioning/IsActive"
    )
    assert [vss_text(x) for x in (True, False, 25.5, 25, "DRIVING_PREPARATION")] == [
        "true", "false", "25.5", "25.0", "DRIVING_PREPARATION"]  # fmt: skip


@pytest.mark.slow
def test_a_vss_only_subscriber_gets_the_estimate_and_the_advice(tmp_path):
    """`packtherm run` publishes the VSS keys beside its payloads; a plain zenoh subscriber
    that knows only VSS reads them as text with KUKSA's `currentValue` attachment."""
    import zenoh

    log = cut_log(tmp_path / "l.log", 1150.0, 1230.0)
    port = free_port()
    run = subprocess.Popen(
        [sys.executable, "-m", "packtherm.service.cli", "run", "--log", str(log), "--speed", "8",
         "--vehicle-id", "bus-V", "--no-state", "--listen", f"tcp/127.0.0.1:{port}"],
        stderr=subprocess.PIPE, text=True, env={**os.environ, "PACKTHERM_PRECOOL_LIMIT_C": "25.6"},
    )  # fmt: skip
    conf = zenoh.Config()
    conf.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    vss: dict[str, list[tuple[str, bytes | None]]] = {}
    estimates: list[dict] = []
    lock = threading.Lock()

    def on_vss(s):
        with lock:
            key = str(s.key_expr).removeprefix("vehicle/bus-V/vss/").replace("/", ".")
            att = s.attachment.to_bytes() if s.attachment is not None else None
            vss.setdefault(key, []).append((s.payload.to_string(), att))

    def on_estimate(s):
        with lock:
            estimates.append(json.loads(s.payload.to_bytes()))

    with zenoh.open(conf) as session:
        subs = [session.declare_subscriber("vehicle/bus-V/vss/**", on_vss),
                session.declare_subscriber("vehicle/bus-V/bms/thermal/estimate", on_estimate)]  # fmt: skip
        _, err = run.communicate(timeout=90)
        time.sleep(0.5)
        for s in subs:
            s.undeclare()
    assert run.returncode == 0, err
    temps = vss[f"{TB}.Temperature.Average"]
    assert len(temps) >= 5 and all(att == b"currentValue" for _, att in temps)
    assert float(temps[-1][0]) == estimates[-1]["temp_c"]
    assert float(vss[f"{TB}.StateOfCharge.Current"][-1][0]) == estimates[-1]["soc_pct"]
    modes = {v for v, _ in vss[f"{BC}.RequestedMode"]}
    assert modes <= {"INACTIVE", "DRIVING_PREPARATION"} and "DRIVING_PREPARATION" in modes
    assert {v for v, _ in vss[f"{BC}.IsActive"]} <= {"true", "false"}
    assert all(ISO.match(v) for v, _ in vss[f"{BC}.StartTime"] + vss[f"{BC}.TargetTime"])
    assert float(vss[f"{TB}.TemperatureForecast.In120s"][-1][0]) > 0


def test_the_kuksa_sink_against_the_kuksa_val_v2_protocol():
    """kuksa.val.v2 PublishValue, as kuksa-client's generated servicer receives it: one
    request per signal, typed as VSS types it. (A stand-in servicer, not a databroker.)"""
    grpc = pytest.importorskip("grpc")
    from kuksa.val.v2 import val_pb2, val_pb2_grpc

    from packtherm.drivers.kuksa_sink import KuksaPublisher

    got: list[tuple[str, str, object]] = []

    class Broker(val_pb2_grpc.VALServicer):
        def PublishValue(self, request, context):  # noqa: N802 (the protocol's name)
            value = request.data_point.value
            which = value.WhichOneof("typed_value")
            got.append((request.signal_id.path, which, getattr(value, which)))
            return val_pb2.PublishValueResponse()

    server = grpc.server(futures.ThreadPoolExecutor(max_workers=2))
    val_pb2_grpc.add_VALServicer_to_server(Broker(), server)
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    try:
        m = VssMapper()
        sink = KuksaPublisher("127.0.0.1", port, {s.path: s.datatype for s in SIGNALS}).open()
        sink.publish(m.values("precool", advice(1001.0, True)))
        sink.publish(m.values("estimate", {"initialised": True, "temp_c": 31.5, "soc_pct": 60.0,
                                           "temp_sigma_k": 0.05, "r_scale": 1.0,
                                           "cooling_scale": 1.0}))  # fmt: skip
        sink.close()
    finally:
        server.stop(0)
    typed = {path: (which, value) for path, which, value in got}
    assert typed[f"{BC}.RequestedMode"] == ("string", "DRIVING_PREPARATION")
    assert typed[f"{BC}.IsActive"] == ("bool", True)
    assert typed[f"{BC}.StartTime"] == ("string", iso8601(1001.0))
    assert typed[f"{TB}.Temperature.Average"] == ("float", 31.5)
    assert sink.failed == 0 and sink.sent == len(got)
    down = KuksaPublisher("127.0.0.1", free_port(), {s.path: s.datatype for s in SIGNALS}).open()
    down.publish(m.values("estimate", {"initialised": True, "temp_c": 30.0}))  # nobody there
    assert down.failed == 1
    down.close()
