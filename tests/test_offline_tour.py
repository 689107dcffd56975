"""The offline tour (`make tour`) runs on a fresh checkout and labels what its numbers are."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_the_tour_runs_and_calls_its_validation_a_self_consistency_check(tmp_path):
    env = dict(
        os.environ,
        OUT=str(tmp_path / "tour"),
        PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
    )
    proc = subprocess.run(
        ["bash", str(ROOT / "tools" / "offline_tour.sh")],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr
    out = proc.stdout
    label = out.index("== self-consistency check")
    mae = out.index("voltage MAE")
    assert label < mae and "not the model's accuracy" in out[label:mae]
    assert "docs/results.md" in out[label:mae]
    assert (ROOT / "docs" / "results.md").is_file()  # what it points to
    for path in ("samples.csv", "validate/report.json", "simulate/drive.csv", "styles/biplot.png"):
        assert (tmp_path / "tour" / path).is_file(), path
