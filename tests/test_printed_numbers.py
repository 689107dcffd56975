"""Numbers printed for people are rounded to meaningful digits; JSON keeps all."""

from __future__ import annotations

import re

import pytest

from packtherm.deploy import bundled
from packtherm.models.numbers import significant
from packtherm.service.cli import main

MAX_DIGITS = 6  # significant digits a printed number may show
NUMBER = re.compile(r"[-+]?\d*\.?\d+(?:e[-+]?\d+)?")


def _too_long(text: str) -> list[str]:
    """Printed numbers with more than MAX_DIGITS significant digits (paths left out)."""
    words = [w for w in text.split() if "/" not in w]
    long = []
    for number in NUMBER.findall(" ".join(words)):
        mantissa = number.lower().split("e")[0].lstrip("+-").replace(".", "").lstrip("0")
        if len(mantissa) > MAX_DIGITS:
            long.append(number)
    return long


@pytest.mark.parametrize(
    ("x", "digits", "text"),
    [
        (20.000000036326934, 4, "20"),
        (693.2012, 4, "693.2"),
        (0.05234, 2, "0.052"),
        (25.000487, 2, "25"),
        (1234.5, 3, "1234"),
        (-0.5, 3, "-0.5"),
        (0.0, 3, "0"),
        (3e-7, 2, "3.0e-07"),
    ],
)
def test_significant(x, digits, text):
    assert significant(x, digits) == text


def test_cell_prints_capacity_rounded(capsys):
    for name in ("lfp-20ah", "lfp-20ah-representative"):
        assert main(["cell", str(bundled(f"cells/{name}.yaml"))]) == 0
        out = capsys.readouterr().out
        assert "capacity 20 Ah" in out and "°C" in out, out
        assert _too_long(out) == [], out


def test_every_command_summary_prints_meaningful_digits(tmp_path, capsys):
    sim = tmp_path / "sim"
    runs = [
        ["simulate", "--cycle", "nedc", "--ambient", "-10", "--out", sim],
        ["validate", sim / "drive.csv", "--out", tmp_path / "val"],
        ["decode", sim / "can.log", "--config", bundled("config/default.yaml")],
        ["estimate", sim / "drive.csv", "--no-plot", "--out", tmp_path / "est"],
        ["styles", "--table", bundled("examples/paper-driver-table.csv"), "--out", tmp_path / "st"],
    ]
    for argv in runs:
        assert main([str(a) for a in argv]) == 0, argv
        io = capsys.readouterr()
        assert _too_long(io.out + io.err) == [], (argv[0], io.out, io.err)
