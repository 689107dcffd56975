"""The "against physics" accuracy check on a committed subset of the accuracy bench's data.

Identify from the PyBaMM DFN reference HPPC at 15/25/35/45 C (chamber, hA 3 W/K; the
bench's files, gzipped), then run the TECM on reference drives it was not fitted on: the
aggressive bus route on a 160S5P pack (cells -2.6C..+4.7C) at 15 C insulated and 25 C
cooled, and the NEDC at 15 C. Targets per drive, the protocol-variant ones
(`PROTOCOL_TARGETS_V`): cell voltage MAE <= 1.5 mV, RMSE <= 2 mV, max <= 10 mV; temperature
max error <= max(0.3 K, 5 % of the rise). The whole bench (`bench/bench_accuracy.py`,
eleven drives, seven protocols) is in docs/results.md.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from packtherm.models.cell.accuracy import PROTOCOL_TARGETS_V, missed_targets
from packtherm.service.cli import main

DATA = Path(__file__).parent / "data" / "reference" / "accuracy"
AMBIENTS_C = (15, 25, 35, 45)
DRIVES = (  # file, pack, cooling hA per cell (W/K)
    ("ref_bus-160s5p-15c-insulated.csv.gz", "160S5P", 0.0),
    ("ref_bus-160s5p-25c-cooled.csv.gz", "160S5P", 1.0),
    ("ref_nedc-15c.csv.gz", "160S20P", 0.0),
)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def identified(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("accuracy") / "cell.yaml"
    hppc = [str(DATA / f"hppc_{a}c.csv.gz") for a in AMBIENTS_C]
    assert main(["identify", *hppc, "--out", str(out), "--report", str(out.parent)]) == 0
    return out


def test_the_physics_cells_end_of_charge_relaxation_is_held(identified):
    # the DFN overshoots at the end of charge (3.76 V at 15 C); that relaxation's slow
    # branch fits none of SOC 1.0's discharge pulses, so the level borrows SOC 0.9's
    levels = json.loads((identified.parent / "report.json").read_text())["levels"]
    top = [lv for lv in levels if lv["soc"] > 0.99]
    assert len(top) == len(AMBIENTS_C)
    for lv in top:
        assert lv["problems"] == [
            "the relaxation before the pulses fits none of them: tau2 and R2 taken from the "
            "level at SOC 0.900"
        ]
    assert not any(lv["problems"] for lv in levels if lv["soc"] < 0.99)


@pytest.mark.parametrize(("drive", "pack", "cooling"), DRIVES, ids=[d[0][4:-7] for d in DRIVES])
def test_identified_tecm_meets_the_targets_on_physics_drives(
    identified, tmp_path, drive, pack, cooling
):
    out = tmp_path / "v"
    args = ["validate", str(DATA / drive), "--cell", str(identified), "--pack", pack]
    assert main([*args, "--cooling", str(cooling), "--out", str(out)]) == 0
    got = json.loads((out / "report.json").read_text())["files"][0]
    assert missed_targets(got, PROTOCOL_TARGETS_V) == [], {
        k: v for k, v in got.items() if k.endswith(("_v", "_k"))
    }
