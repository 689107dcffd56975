"""A CAN log that cannot be read is one line naming the file, exit 2.

python-can raises parser-specific exceptions (BLFParseError, NotImplementedError for MF4
without asammdf, struct errors, ...) or skips what it does not recognise (ASC); `decode`
and `replay` turn every such case into one line: which file, how many lines could not be
read and the first one's number and text.
"""

from __future__ import annotations

import gzip
import json
import logging

import can.io.mf4
import pytest
from can_synth import DEFAULT_CONFIG, encode_drive, load, synthetic_drive, write_log

from packtherm.drivers.can_source import SourceError
from packtherm.drivers.log_source import LogSource
from packtherm.service.cli import main

GARBAGE = bytes(range(256)) * 8  # no newline-free run of text, every byte value
LINES_FIRST_1 = "unreadable lines; first at line 1: '"


def _one_line_exit_2(capsys, argv):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def _write(path, content: bytes):
    path.write_bytes(content)
    return path


CASES = [
    # (file name, content, what the line must say)
    ("garbage.blf", GARBAGE, ["garbage.blf", "not a readable blf CAN log", "BLFParseError"]),
    ("short.blf", b"LOGG", ["short.blf", "not a readable blf CAN log", "ends early"]),
    ("garbage.log", GARBAGE, ["no CAN frames could be read from", "garbage.log", LINES_FIRST_1]),
    ("empty.log", b"", ["no CAN frames could be read from", "empty.log", "the file is empty"]),
    ("garbage.asc", GARBAGE, ["no CAN frames could be read from", "garbage.asc", LINES_FIRST_1]),
    ("blank.asc", b"\n\n", ["blank.asc", "the file is empty"]),
    ("text.log", b"hello\nworld\n", ["text.log", "2 unreadable lines; first at line 1: 'hello'"]),
    ("garbage.log.gz", GARBAGE, ["garbage.log.gz", "no CAN frames could be read"]),
    ("packed.log.gz", gzip.compress(b"no frame\n"), ["packed.log.gz", "1 unreadable line; first"]),
    ("drive.xyz", b"", ["drive.xyz"]),
]


@pytest.mark.parametrize(("name", "content", "needles"), CASES, ids=[c[0] for c in CASES])
@pytest.mark.parametrize("command", ["decode", "replay"])
def test_an_unreadable_log_is_one_line_naming_the_file(
    tmp_path, capsys, name, content, needles, command
):
    path = _write(tmp_path / name, content)
    if command == "decode":
        argv = ["decode", str(path), "--config", str(DEFAULT_CONFIG)]
    else:  # fails before the bus is opened, so any interface name will do
        argv = ["replay", str(path), "--interface", "virtual", "--channel", "bad-logs"]
    err = _one_line_exit_2(capsys, argv)
    for needle in needles:
        assert needle in err, err
    assert "unpack" not in err  # no Python message about the parser's internals


def test_mf4_without_asammdf_says_how_to_get_it(tmp_path, capsys, monkeypatch):
    """python-can's reader without asammdf (what `pip install packtherm` alone has)."""
    monkeypatch.setattr(can.io.mf4, "asammdf", None)
    path = _write(tmp_path / "drive.mf4", GARBAGE)
    err = _one_line_exit_2(capsys, ["decode", str(path), "--config", str(DEFAULT_CONFIG)])
    assert "drive.mf4" in err and "asammdf" in err and "packtherm[mf4]" in err


def test_mf4_with_asammdf_reads_what_python_can_writes(tmp_path):
    config, db = load(DEFAULT_CONFIG)
    frames = encode_drive(config, db, synthetic_drive(n_s=3))
    path = write_log(frames, tmp_path / "drive.mf4")
    with LogSource(path) as source:
        got = list(source)
    assert [(m.arbitration_id, bytes(m.data)) for _, m in got] == [
        (m.arbitration_id, bytes(m.data)) for m in frames
    ]


def test_a_log_with_some_bad_lines_reports_the_first_and_goes_on(tmp_path, capsys, caplog):
    config, db = load(DEFAULT_CONFIG)
    good = write_log(encode_drive(config, db, synthetic_drive(n_s=5)), tmp_path / "g.log")
    lines = good.read_text().splitlines()
    lines[3:3] = ["this is not a frame", "(1.0) vcan0"]
    path = tmp_path / "mixed.log"
    path.write_text("\n".join(lines) + "\n")
    with caplog.at_level(logging.WARNING, logger="packtherm.can"), LogSource(path) as source:
        n = sum(1 for _ in source)
    assert n == len(lines) - 2 and source.unreadable == 2
    assert source.first_unreadable == "at line 4: 'this is not a frame'"
    warnings = [r.getMessage() for r in caplog.records]
    assert len(warnings) == 1 and "2 unreadable line(s) skipped (first at line 4" in warnings[0]

    rc = main(["decode", str(path), "--config", str(DEFAULT_CONFIG), "--json"])
    report = json.loads(capsys.readouterr().out)
    assert rc == 0 and report["unreadable_log_entries"] == 2
    assert report["first_unreadable_log_entry"] == "at line 4: 'this is not a frame'"
    rc = main(["decode", str(path), "--config", str(DEFAULT_CONFIG)])
    res = capsys.readouterr()
    assert "unreadable log entries: 2 (first at line 4: 'this is not a frame')" in res.out
    assert res.err == ""  # said once, in the summary


def test_the_source_fails_when_made_not_when_iterated(tmp_path):
    with pytest.raises(SourceError, match=r"^no CAN frames could be read from .*x\.log"):
        LogSource(_write(tmp_path / "x.log", b"junk\n"))
