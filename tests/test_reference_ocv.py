"""`packtherm reference ocv`: the low-rate pseudo-OCV test on the physics cell (PyBaMM)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pybamm", reason="the 'reference' extra (PyBaMM) is not installed")

from packtherm.drivers.csv_log import read_hppc_log
from packtherm.models.identification.ocv import sweep_ocv
from packtherm.models.reference import parameters as ref
from packtherm.service.cli import main

pytestmark = pytest.mark.physics


def test_ocv_command_writes_a_closed_sweep_and_uses_the_cache(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("PACKTHERM_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "ocv.csv"
    args = ["reference", "ocv", "--ambient", "25", "--cooling", "3", "--rate", "0.2"]
    args += ["--sample", "120", "--model", "SPMe", "--out", str(out)]
    assert main(args) == 0
    d = read_hppc_log(out)
    # from a rested full charge (OCV 3.65 V), down to SOC 0.01 and back by charge counting
    assert d["voltage_v"][0] == pytest.approx(ref.VOLTAGE_MAX_V, abs=1e-3)
    assert d["soc_pct"].min() == pytest.approx(1.0, abs=0.01)
    assert d["soc_pct"][-1] == pytest.approx(100.0, abs=1e-3)
    assert np.max(np.abs(d["current_a"])) == pytest.approx(0.2 * ref.CAPACITY_AH, rel=1e-6)
    _, ocv, half_gap = sweep_ocv(d["time_s"], d["current_a"], d["voltage_v"], d["soc_pct"] / 100)
    assert np.all(np.diff(ocv) > 0)  # LFP/graphite OCV rises with SOC
    assert np.all(half_gap > 0)  # discharge below, charge above the OCV
    capsys.readouterr()
    out.unlink()
    assert main(args) == 0
    assert "copied from cache" in capsys.readouterr().out and out.is_file()


@pytest.mark.parametrize(
    ("extra", "expect"),
    [
        (["--rate", "5"], "--rate"),
        (["--sample", "0"], "--sample"),
        (["--ambient", "99"], "--ambient"),
    ],
)
def test_bad_ocv_arguments_give_one_line(tmp_path, capsys, extra, expect):
    args = ["reference", "ocv", "--ambient", "25", "--out", str(tmp_path / "o.csv"), *extra]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and expect in err
