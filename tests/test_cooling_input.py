"""The chiller's cooling as a CAN input: a vehicle that sends the heat its coolant takes
out of the pack (`signals: cooling_w`) has it in the estimator's model each tick and in the
estimate payload; one that does not send it loses nothing (0 W, not reported missing).

Checked against energy: over a replay whose sensor reads the same with and without the
chiller frames, the cooled estimate ends lower, by no more than the heat removed over the
pack's heat capacity (the Kalman correction pulls it back towards the unchanged sensor)."""

from __future__ import annotations

import can
import cantools
import numpy as np
import yaml
from service_helpers import check_payload, cut_log
from test_service_runner import run_log

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.service.onboard.config import load_config

CHILLER = """
BO_ 1100 TMS_Chiller: 8 TMS
 SG_ ChillerHeatRemoved : 0|16@1+ (1,0) [0|20000] "W" PACKTHERM
"""
COOLING_W = 8000.0
FROM_S, LOG_S = 60, 240


def _config(tmp_path, mapped: bool):
    dbc = tmp_path / "bus-with-chiller.dbc"
    dbc.write_text(bundled("can/packtherm.dbc").read_text() + CHILLER)
    doc = yaml.safe_load(bundled("config/default.yaml").read_text())
    doc["can"]["dbc"] = str(dbc)
    doc["state"] = {"dir": str(tmp_path / "state")}
    if mapped:
        doc["signals"]["cooling_w"] = {"message": "TMS_Chiller", "signal": "ChillerHeatRemoved",
                                       "min": 0, "max": 20000, "sample": "mean"}  # fmt: skip
    path = tmp_path / f"config-{mapped}.yaml"
    path.write_text(yaml.safe_dump(doc))
    return load_config(path, env={}), dbc


def _log_with_chiller(tmp_path, dbc) -> tuple:
    base = cut_log(tmp_path / "drive.log", 0.0, LOG_S)
    frames = list(can.LogReader(str(base)))
    msg = cantools.database.load_file(str(dbc)).get_message_by_name("TMS_Chiller")
    t0 = frames[0].timestamp
    chiller = [can.Message(timestamp=t0 + k + 0.5, arbitration_id=msg.frame_id,
                           data=msg.encode({"ChillerHeatRemoved": COOLING_W}), is_extended_id=False)
               for k in range(FROM_S, LOG_S - 1)]  # fmt: skip
    out = tmp_path / "drive-chiller.log"
    with can.Logger(str(out)) as logger:
        for m in sorted(frames + chiller, key=lambda m: m.timestamp):
            logger.on_message_received(m)
    return base, out, len(chiller)


def test_the_chillers_cooling_reaches_the_estimator_and_the_payload(tmp_path):
    config, dbc = _config(tmp_path, mapped=True)
    base, cooled_log, n_chiller = _log_with_chiller(tmp_path, dbc)
    _, cooled = run_log(config, cooled_log, save_state=False)
    _, plain = run_log(config, base, save_state=False)
    est_c, est_p = cooled.of("estimate"), plain.of("estimate")
    assert len(est_c) == len(est_p) >= LOG_S - 2
    check_payload("estimate", est_c[-1])
    used = np.array([e["cooling_w"] for e in est_c])
    assert used[FROM_S + 2 : -2].tolist() == [COOLING_W] * len(used[FROM_S + 2 : -2])
    assert not used[: FROM_S - 1].any()  # before the chiller's first frame: 0 (stale)
    assert not any(e["cooling_w"] for e in est_p)  # mapped, never sent: 0
    assert plain.of("health")[-1]["stale_ticks"]["cooling_w"] >= len(est_p) - 1  # and counted
    assert cooled.of("health")[-1]["stale_inputs"] == []

    cell = load_cell_parameters(config.cell_path)
    heat_capacity_j_per_k = config.pack.cells * cell.thermal_mass_j_per_k
    bound_k = used.sum() * 1.0 / heat_capacity_j_per_k  # all of it, open loop
    drop_k = est_p[-1]["temp_c"] - est_c[-1]["temp_c"]
    assert 0.1 * bound_k < drop_k <= bound_k * 1.001, (drop_k, bound_k, n_chiller)
    print(
        f"\ncooling {used.sum() / 1e3:.0f} kJ: open-loop bound {bound_k:.3f} K, estimate {drop_k:.3f} K lower"
    )


def test_a_vehicle_without_a_chiller_signal_loses_nothing(tmp_path):
    config, _ = _config(tmp_path, mapped=False)
    assert "cooling_w" not in config.missing_inputs()
    _, sink = run_log(config, cut_log(tmp_path / "d.log", 0.0, 30.0), save_state=False)
    health = sink.of("health")[-1]
    assert health["stale_ticks"]["cooling_w"] == 0 and health["stale_inputs"] == []
    assert {e["cooling_w"] for e in sink.of("estimate")} == {0.0}
