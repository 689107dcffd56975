"""Whose state a service resumes: its own vehicle's, for its cell and model, from before its
first tick on the frames' clock, and not while another process uses it. A vehicle id that
would split or widen the zenoh keys (or name another file) is refused at config time."""

from __future__ import annotations

import logging
import os

import pytest
from service_helpers import cut_log
from test_service_runner import ListSink, make_config, run_log

from packtherm.deploy import bundled
from packtherm.service.cli import main
from packtherm.service.onboard.config import ConfigError, load_config
from packtherm.service.onboard.runner import Runner


@pytest.fixture(scope="module")
def log_60s(tmp_path_factory):
    return cut_log(tmp_path_factory.mktemp("state-logs") / "a.log", 0.0, 60.0)


def resumed_run(config, log):
    runner = Runner(config, ListSink(), log_path=log, speed=0)
    runner.resume()
    runner.run()
    return runner


def test_a_replay_started_again_does_not_resume_its_own_future(tmp_path, log_60s, caplog):
    config = make_config(tmp_path, **{"state.max_age_s": 1e12})
    first = resumed_run(config, log_60s)
    assert first.state.resume.reason == "no state file" and first.state.saves >= 1
    with caplog.at_level(logging.WARNING, logger="packtherm.service"):
        again = resumed_run(config, log_60s)
    reason = again.state.resume.reason
    assert reason.startswith("not resumed: saved at 2023-11-14 22:14:20 UTC on the frames' clock")
    assert "60 s after this run's first tick at 2023-11-14 22:13:20 UTC" in reason
    assert [r.getMessage() for r in caplog.records] == [f"state {again.state_path}: {reason}"]
    assert again.sink.of("health")[-1]["state"]["resumed"] == reason
    # the same log gives the same forecasts, not a run continued from its own end
    assert again.sink.of("forecast") == first.sink.of("forecast")


def test_two_vehicles_never_share_a_state(tmp_path, log_60s):
    a = resumed_run(make_config(tmp_path, vehicle_id="bus-A"), log_60s)
    b = resumed_run(make_config(tmp_path, vehicle_id="bus-B"), log_60s)
    assert a.state_path != b.state_path and a.state_path.parent == b.state_path.parent
    assert b.state.resume.reason == "no state file"  # bus-A's file is not bus-B's
    assert sorted(p.name for p in a.state_path.parent.glob("*.json")) == [
        "bus-A.json",
        "bus-B.json",
    ]


def test_a_state_of_another_cell_is_refused_naming_the_file(tmp_path, log_60s):
    config = make_config(tmp_path)
    run_log(config, log_60s)
    cell = tmp_path / "cell.yaml"
    cell.write_text(bundled("cells/lfp-20ah.yaml").read_text() + "\n# another copy\n")
    other = Runner(make_config(tmp_path, cell=str(cell)), ListSink(), log_path=log_60s, speed=0)
    assert other.resume().startswith("not resumed: saved for another cell file (sha256 ")


def test_a_second_service_of_the_same_vehicle_neither_resumes_nor_overwrites(tmp_path, log_60s):
    config = make_config(tmp_path, **{"state.max_age_s": 1e12})
    holder = Runner(config, ListSink(), log_path=log_60s, speed=0)
    assert holder.resume() == "no state file"
    second = Runner(config, ListSink(), log_path=log_60s, speed=0)
    assert second.resume().endswith(f"pid {os.getpid()}): neither resumed nor saved")
    second.run()
    assert not second.state_path.exists() and second.sink.of("forecast")
    holder.run()  # releases the lock when it ends
    assert holder.state_path.exists()
    assert Runner(config, ListSink(), log_path=log_60s, speed=0).resume().startswith("found")


@pytest.mark.parametrize("bad", ["bus/001", "bus-*", "bus$1", "@bus", "bus 1", "..", "a" * 65])
def test_a_vehicle_id_that_is_not_one_key_chunk_is_refused(bad):
    with pytest.raises(ConfigError, match=r"vehicle_id: must be 1-64 letters, digits"):
        load_config(overrides={"vehicle_id": bad})


def test_a_bad_vehicle_id_on_the_command_line_is_one_line_and_exit_78(capsys):
    assert main(["run", "--vehicle-id", "fleet/bus-001", "--no-state"]) == 78
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "vehicle_id: must be 1-64 letters" in err and "'fleet/bus-001'" in err
