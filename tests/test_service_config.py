"""The service config: defaults, PACKTHERM_* environment over the file, flags over both,
one-line errors naming the key and value, and what is done about inputs the bus lacks."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from packtherm.deploy import bundled
from packtherm.service.onboard.config import ConfigError, load_config

DEFAULT = bundled("config/default.yaml")


def write(tmp_path, doc) -> str:
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(doc))
    return str(path)


def bundled_doc() -> dict:
    doc = yaml.safe_load(DEFAULT.read_text())
    doc["can"]["dbc"] = str(bundled("can/packtherm.dbc"))
    return doc


def test_the_bundled_config_and_its_defaults():
    c = load_config(env={})
    assert c.vehicle_id == "bus-001" and str(c.pack) == "160S20P" and c.cooling_w_per_k == 0.0
    assert c.scenarios == ("heat-average", "recent") and c.advice_scenario == "heat-average"
    assert c.precool.limit_c == 35.0 and c.horizon_s == 120
    assert c.cell_path.name == "lfp-20ah.yaml" and c.model_path.name == "narx-city-bus.npz"
    assert c.estimator["sensor_step_k"] == 0.5  # the bundled DBC's temperature resolution
    assert c.zenoh.mode == "peer" and c.zenoh.listen is None
    assert c.zenoh.default_listen == ("tcp/127.0.0.1:7447",)
    assert c.missing_inputs() == {}


def test_environment_over_the_file_and_overrides_over_both(tmp_path):
    env = {"PACKTHERM_PRECOOL_LIMIT_C": "33.5", "PACKTHERM_VEHICLE_ID": "bus-042",
           "PACKTHERM_ZENOH_CONNECT": "tcp/10.0.0.1:7447, tcp/10.0.0.2:7447",
           "PACKTHERM_STATE_DIR": str(tmp_path), "PACKTHERM_CACHE_DIR": "x"}  # fmt: skip
    c = load_config(env=env)
    assert c.precool.limit_c == 33.5 and c.vehicle_id == "bus-042"
    assert c.zenoh.connect == ("tcp/10.0.0.1:7447", "tcp/10.0.0.2:7447")
    assert c.state_dir == tmp_path
    c = load_config(env=env, overrides={"vehicle_id": "bus-007", "precool.limit_c": 30.0})
    assert c.vehicle_id == "bus-007" and c.precool.limit_c == 30.0


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (
            lambda d: d["precool"].update(limit_c="hot"),
            "precool.limit_c: must be a finite number, got 'hot'",
        ),
        (
            lambda d: d["pack"].update(layout="160X20"),
            "pack.layout: pack layout must look like '160S20P'",
        ),
        (
            lambda d: d["forecast"].update(scenarios=[]),
            "forecast.scenarios: must name at least one",
        ),
        (lambda d: d["forecast"].update(advice_scenario="oracle"), "forecast.advice_scenario:"),
        (lambda d: d.update(precooling={}), "precooling: unknown key"),
        (lambda d: d["state"].update(save_every=3), "state.save_every: unknown key"),
        (lambda d: d["signals"].pop("current_a"), "signals: must map current_a"),
        (lambda d: d["inputs"].update(wind_kmh=3.0), "inputs.wind_kmh: unknown key"),
        (lambda d: d.update(model="nope.npz"), "model: file not found"),
        (
            lambda d: d["zenoh"].update(mode="mesh"),
            "zenoh.mode: must be one of peer, client, router",
        ),
        (lambda d: d["estimator"].update(q_temp_k=-1), "q_temp_k"),
    ],
)
def test_errors_name_the_key_and_the_value(tmp_path, edit, needle):
    doc = bundled_doc()
    edit(doc)
    with pytest.raises(ConfigError) as err:
        load_config(write(tmp_path, doc), env={})
    msg = str(err.value)
    assert needle in msg and "\n" not in msg, msg


def test_a_bad_environment_value_names_the_variable():
    with pytest.raises(
        ConfigError, match="PACKTHERM_STATE_SAVE_EVERY_S: must be a number, got 'often'"
    ):
        load_config(env={"PACKTHERM_STATE_SAVE_EVERY_S": "often"})


def test_inputs_the_bus_lacks_are_said_at_start_with_what_is_done_instead(tmp_path):
    doc = bundled_doc()
    del doc["signals"]["ambient_c"], doc["signals"]["accel_pedal_pct"]
    doc["inputs"] = {"ambient_c": 25.0}
    path = write(tmp_path, doc)
    missing = load_config(path, env={}).missing_inputs()
    assert missing == {"accel_pedal_pct": "not used (held at 0)", "ambient_c": "constant 25"}
    log = bundled("logs/bus-route-aggressive-25c.log.gz")
    proc = subprocess.run(
        [sys.executable, "-m", "packtherm.service.cli", "run", "--config", path, "--log", str(log),
         "--speed", "0", "--no-state", "--listen", "tcp/127.0.0.1:0"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "input ambient_c not on the bus: constant 25" in proc.stderr


def test_the_bundled_file_states_the_defaults_the_code_has(tmp_path):
    """deploy/config/default.yaml documents every key at its default: the same config as
    one that leaves every section out (the defaults are stated once, in SECTIONS)."""
    from dataclasses import replace

    from packtherm.deploy import DEFAULT_CONFIG, bundled
    from packtherm.service.onboard.config import CAN_SECTIONS, SECTIONS

    full = yaml.safe_load(bundled(DEFAULT_CONFIG).read_text())
    for section, defaults in SECTIONS.items():  # every key of every section is written out
        if defaults:
            assert set(full[section]) == set(defaults), section
    bare = {k: v for k, v in full.items() if k in CAN_SECTIONS}
    bare["can"]["dbc"] = str(bundled("can/packtherm.dbc"))
    path = tmp_path / "bare.yaml"
    path.write_text(yaml.safe_dump(bare))
    a = load_config(bundled(DEFAULT_CONFIG), env={})
    b = load_config(path, env={})
    assert replace(b, source=a.source, can=a.can) == a
