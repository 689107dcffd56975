"""The README's examples run as written, and say what the commands write."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from test_styles_cli import _drive, _write_with_districts

from packtherm.deploy import bundled
from packtherm.service.cli import main

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
USAGE = ROOT / "docs" / "usage.md"


def _section(title: str) -> str:
    """A section of docs/usage.md (the commands' page)."""
    text = USAGE.read_text()
    start = text.index(f"## {title}")
    end = text.find("\n## ", start + 1)
    return text[start : end if end > 0 else None]


def _code_lines(section: str) -> list[str]:
    """The indented example lines of a README section, without placeholders."""
    lines = [line[4:] for line in section.splitlines() if line.startswith("    ")]
    return [line for line in lines if "[" not in line]


@pytest.mark.slow
def test_the_styles_example_runs_end_to_end(tmp_path):
    """Four simulated drivers, split by the district column simulate writes."""
    lines = [
        line
        for line in _code_lines(_section("Analyse driving styles"))
        if "out/A" in line or "$d" in line
    ]
    assert any(line.startswith("for d in") for line in lines), lines
    assert any("--segments district" in line for line in lines), lines
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    for line in lines:
        proc = subprocess.run(
            ["bash", "-ec", line], cwd=tmp_path, env=env, capture_output=True, text=True
        )
        assert proc.returncode == 0, (line, proc.stderr)
    out = tmp_path / "out" / "styles"
    assert "12 rows: KMO" in proc.stdout
    features = (out / "features.csv").read_text().splitlines()
    assert features[0].startswith("driver,district,")
    rows = {tuple(r.split(",")[:2]) for r in features[1:]}
    assert rows == {(d, s) for d in "ABCD" for s in "ABC"}  # named by folder, split by district


def _listed(section: str, mode: str) -> set[str]:
    """File names in backticks on the README's bullet for `mode` (up to the next bullet)."""
    match = re.search(rf"^- {re.escape(mode)}:(.*?)(?=^- |\n\n)", section, re.S | re.M)
    assert match, mode
    return set(re.findall(r"`([\w.-]+\.(?:png|json|md|csv))`", match.group(1)))


def test_the_readme_lists_what_each_styles_mode_writes(tmp_path, capsys):
    section = _section("Analyse driving styles")
    table = tmp_path / "table"
    assert main(["styles", "--table", str(bundled("examples/paper-driver-table.csv")),
                 "--out", str(table)]) == 0  # fmt: skip
    assert _listed(section, "`--table`") == {p.name for p in table.iterdir()}
    logs = tmp_path / "logs"
    drives = []
    for k, accel in enumerate((0.6, 1.0, 1.4, 1.8)):  # stop-and-go drives with districts
        path = tmp_path / f"{k}.csv"
        _write_with_districts(path, _drive(accel, seed=k))
        drives.append(str(path))
    assert main(["styles", *drives, "--segments", "district", "--out", str(logs)]) == 0
    assert _listed(section, "drive logs") == {p.name for p in logs.iterdir()}
    capsys.readouterr()
