"""What a new user hit on a fresh clone (round 2): each finding of the issue, as a test.

Typos inside a config section and in environment variables, a busy Zenoh port, files
handed to the wrong command, inputs checked before the service starts, a pre-cool
recommendation at zero power, a listener that starts first, the subcommand's usage,
a quick `--help`, `--speed 0` in words, and an interrupted demo.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from service_helpers import cut_log, free_port

from packtherm.deploy import bundled
from packtherm.models.forecast.precool import PrecoolAdvisor, PrecoolSettings
from packtherm.service.cli import main
from packtherm.service.commands import run as run_command
from packtherm.service.commands.listen import format_line
from packtherm.service.onboard.config import ConfigError, load_config

CONFIG = bundled("config/default.yaml")
DRIVE_CSV = bundled("logs/bus-route-aggressive-25c.drive.csv")
CARD = bundled("models/narx-city-bus.json")
PACKTHERM = [sys.executable, "-m", "packtherm.service.cli"]


@pytest.fixture(scope="module")
def short_log(tmp_path_factory) -> Path:
    return cut_log(tmp_path_factory.mktemp("r2") / "short.log", 0.0, 20.0)


def _config_with(tmp_path: Path, edit) -> Path:
    doc = yaml.safe_load(CONFIG.read_text())
    doc["can"]["dbc"] = str(bundled("can/packtherm.dbc"))
    edit(doc)
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _last_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines, err
    return lines[-1]


# 1. a typo inside any section is refused, naming the nearest key


@pytest.mark.parametrize(
    ("section", "typo", "meant"),
    [
        ("can", "chanel", "channel"),
        ("sampler", "stale_after", "stale_after_s"),
        ("precool", "limt_c", "limit_c"),
        ("zenoh", "conect", "connect"),
        ("state", "max_age", "max_age_s"),
    ],
)
def test_an_unknown_key_in_any_section_is_refused_with_the_nearest(tmp_path, section, typo, meant):
    path = _config_with(tmp_path, lambda d: d[section].update({typo: "vcan0"}))
    with pytest.raises(ConfigError) as err:
        load_config(path, env={})
    text = str(err.value)
    assert f"{section}.{typo}: unknown key" in text and f"did you mean {meant!r}" in text


def test_a_typo_under_can_exits_78_in_one_line(tmp_path, capsys):
    path = _config_with(tmp_path, lambda d: d["can"].update(chanel="vcan0"))
    assert main(["run", "--config", str(path), "--no-state"]) == 78
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "can.chanel" in err and "reading" not in err


def test_python_can_options_of_the_interface_are_still_accepted(tmp_path):
    path = _config_with(
        tmp_path, lambda d: d["can"].update(bitrate=500000, receive_own_messages=True)
    )
    assert load_config(path, env={}).can.bus_options == {
        "bitrate": 500000,
        "receive_own_messages": True,
    }


# 2. a PACKTHERM_ variable that names no key


def test_a_misspelt_environment_variable_is_named_with_the_nearest_known_one():
    with pytest.raises(ConfigError) as err:
        load_config(env={"PACKTHERM_PRECOOL_LIMT_C": "30"})
    text = str(err.value)
    assert text.startswith("PACKTHERM_PRECOOL_LIMT_C: names no configuration key")
    assert "PACKTHERM_PRECOOL_LIMIT_C" in text and "\n" not in text


def test_packtherm_variables_read_elsewhere_are_not_config_errors(tmp_path):
    env = {"PACKTHERM_CACHE_DIR": str(tmp_path), "PACKTHERM_REQUIRE_VCAN_VM": "1"}
    assert load_config(env=env).precool.limit_c == 35.0


# 3. a busy Zenoh port is a runtime condition: one line naming the endpoint, not exit 78


def test_a_busy_zenoh_port_exits_75_naming_the_endpoint(short_log, monkeypatch, capsys):
    monkeypatch.setattr(run_command, "OPEN_RETRIES_S", (0.1,))
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        endpoint = f"tcp/127.0.0.1:{busy.getsockname()[1]}"
        rc = main(["run", "--log", str(short_log), "--no-state", "--listen", endpoint])
    err = capsys.readouterr().err
    assert rc == 75, err
    last = _last_line(err)
    assert endpoint in last and "in use" in last
    assert ".rs:" not in err and "config error" not in err


# 4. and 5. a file handed to the command that does not read it


def test_a_drive_csv_given_as_a_can_log_says_what_it_is_and_who_reads_it(capsys):
    assert main(["run", "--log", str(DRIVE_CSV), "--no-state"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "drive log CSV, not a CAN log" in err and "packtherm validate" in err
    assert "unpack" not in err


def test_the_model_card_given_as_the_model_names_the_npz(tmp_path, capsys):
    args = ["evaluate", str(DRIVE_CSV), "--model", str(CARD), "--out", str(tmp_path / "e")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "card" in err and "narx-city-bus.npz" in err
    assert "pickled" not in err


# 6. inputs are checked before the service announces itself


def test_a_missing_log_is_said_before_the_publishing_banner(tmp_path, capsys):
    assert main(["run", "--log", str(tmp_path / "nosuch.log"), "--no-state"]) == 2
    err = capsys.readouterr().err
    assert "no such file" in err and "publishing on" not in err and err.count("\n") == 1


# 7. a recommendation never asks for 0 kW


def test_a_recommendation_asks_for_at_least_the_chillers_least_output():
    settings = PrecoolSettings(limit_c=35.0, hysteresis_k=0.5, min_on_s=0, min_off_s=0)
    adv = PrecoolAdvisor(settings, 160 * 5 * 693.24)
    grazing = np.full(120, 34.0)
    grazing[-1] = 35.0001  # reaches the limit at 120 s by 0.1 mK: ~0.5 W
    on = adv.update(grazing, 0.0)
    assert on.recommend and 0 < on.required_power_w < 1.0
    assert on.cooling_power_w == settings.min_power_w
    held = adv.update(np.full(120, 34.8), 1.0)  # below the limit, within the hysteresis
    assert held.recommend and held.required_power_w == 0 and held.cooling_power_w == 1000.0
    off = adv.update(np.full(120, 30.0), 2.0)
    assert not off.recommend and off.cooling_power_w == 0.0
    forecast = {"timestamp_unix_s": 0.0, "vehicle_id": "bus-001", "temp_now_c": 34.0,
                "scenarios": [{"temps_c": list(grazing), "peak_c": 35.0001, "peak_in_s": 120}]}  # fmt: skip
    line = format_line(forecast, on.to_dict())
    assert line.endswith("YES 1.0 kW") and "0.0 kW" not in line


# 8. a listener that starts first, misses, and waiting


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_the_listener_says_it_waits_counts_misses_and_names_ticks_not_received(capsys):
    from packtherm.service.commands.listen import Status

    clock = _Clock()
    status = Status("tcp/127.0.0.1:7447", sys.stderr, clock)
    clock.t = 1.0
    status.idle(0)
    assert capsys.readouterr().err == ""  # not at once
    clock.t = 2.5
    status.idle(0)
    assert "waiting for tcp/127.0.0.1:7447" in capsys.readouterr().err
    status.heard(0)
    status.tick("bus-001", 21)  # the first 20 came before this listener joined
    status.tick("bus-001", 22)
    status.tick("bus-001", 30)
    status.heard(3)
    status.summary(10, "forecasts")
    err = capsys.readouterr().err.splitlines()
    assert "bus-001: forecast ticks 1-20 not received (before this listener heard it)" in err[0]
    assert "bus-001: forecast ticks 23-29 not received (lost)" in err[1]
    assert "missed 3 sample(s)" in err[2] and err[3].endswith("3 sample(s) missed")


@pytest.mark.slow
def test_a_listener_started_before_the_service_shows_every_forecast(short_log):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    listen = subprocess.Popen(
        [*PACKTHERM, "listen", "--json", "--key", "forecast", "--seconds", "14", "-e", endpoint],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    time.sleep(3.0)  # the listener waits for a service that is not there yet
    run = subprocess.run(
        [*PACKTHERM, "run", "--log", str(short_log), "--speed", "5", "--no-state",
         "--listen", endpoint], capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    out, err = listen.communicate(timeout=30)
    ticks = [int(line.split('"tick":')[1].split(",")[0]) for line in out.splitlines()]
    assert ticks and ticks[0] == 1 and ticks == list(range(1, len(ticks) + 1)), err
    assert f"waiting for {endpoint}" in err
    assert f"{len(ticks)} lines shown, 0 sample(s) missed" in err


# 9. 10. 11. the command line


def test_an_unknown_option_prints_the_subcommands_usage(capsys):
    with pytest.raises(SystemExit) as done:
        main(["run", "--lgo", "x"])
    err = capsys.readouterr().err
    assert done.value.code == 2 and err.startswith("usage: packtherm run ")
    assert "unrecognized arguments: --lgo x" in err


def test_help_and_version_import_no_command_module():
    code = (
        "import sys, contextlib, io\n"
        "from packtherm.service import cli\n"
        "for argv in (['--version'], ['--help']):\n"
        "    with contextlib.suppress(SystemExit), contextlib.redirect_stdout(io.StringIO()):\n"
        "        cli.main(argv)\n"
        "heavy = [m for m in ('numpy', 'zenoh', 'can', 'cantools', 'scipy', 'matplotlib')\n"
        "         if m in sys.modules]\n"
        "commands = [m for m in sys.modules if m.startswith('packtherm.service.commands.')]\n"
        "print(heavy, commands)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[] []", out.stdout


def test_speed_0_is_announced_as_fast_as_possible(short_log, capsys):
    assert main(["run", "--log", str(short_log), "--speed", "0", "--no-state",
                 "--listen", f"tcp/127.0.0.1:{free_port()}"]) == 0  # fmt: skip
    err = capsys.readouterr().err
    assert "as fast as possible" in err and " at 0x" not in err


# 12. an interrupted demo


def test_an_interrupted_demo_says_so_and_leaves_no_empty_folder(tmp_path, monkeypatch, capsys):
    from packtherm.service.commands import demo

    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(demo, "_demo", interrupted)
    out = tmp_path / "out" / "demo"
    assert main(["demo", "--out", str(out)]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
