"""CSV logs read the same plain and gzipped; a broken .gz is one clear error."""

from __future__ import annotations

import gzip

import numpy as np
import pytest

from packtherm.drivers.csv_log import LogFormatError, read_drive_log

HEADER = "time_s,speed_kmh,accel_mps2,accel_pedal_pct,current_a,voltage_v,soc_pct,temp_c,ambient_c"


def _drive_text(n: int = 20) -> str:
    rows = [f"{k}.0,10.0,0.1,20.0,{5.0 * k},520.0,{90.0 - 0.01 * k},25.0,25.0" for k in range(n)]
    return "\n".join([HEADER, *rows]) + "\n"


def test_gzipped_log_reads_the_same_as_plain(tmp_path):
    plain, packed = tmp_path / "d.csv", tmp_path / "d.csv.gz"
    plain.write_text(_drive_text())
    packed.write_bytes(gzip.compress(_drive_text().encode()))
    a, b = read_drive_log(plain), read_drive_log(packed)
    assert set(a) == set(b)
    for key in a:
        assert np.array_equal(a[key], b[key]), key


@pytest.mark.parametrize(
    ("content", "message"),
    [(b"not gzip at all", "not a gzip file"), (gzip.compress(b"x" * 500)[:20], "truncated")],
    ids=["not-gzip", "truncated"],
)
def test_broken_gz_names_the_file(tmp_path, content, message):
    bad = tmp_path / "bad.csv.gz"
    bad.write_bytes(content)
    with pytest.raises(LogFormatError) as exc:
        read_drive_log(bad)
    assert str(bad) in str(exc.value) and message in str(exc.value)
    assert len(str(exc.value).splitlines()) == 1


def test_drive_logs_carry_a_district_column_and_readers_keep_extra_columns(tmp_path):
    """simulate writes each second's district; every drive-log reader accepts it."""
    from packtherm.drivers.csv_log import DRIVE_COLUMNS, read_drive_log, write_drive_log
    from packtherm.service.commands.reference.drive import _read_source

    n = 4
    table = {c: np.linspace(1.0, 2.0, n) for c in DRIVE_COLUMNS}
    table["time_s"] = np.arange(n, dtype=float)
    table["soc_pct"] = np.full(n, 80.0)
    table["temp_c"] = table["ambient_c"] = np.full(n, 25.0)
    table["district"] = np.array(["A", "A", "B", ""])
    path = tmp_path / "drive.csv"
    write_drive_log(path, table)
    assert path.read_text().splitlines()[0] == ",".join([*DRIVE_COLUMNS, "district"])
    for log in (read_drive_log(path), _read_source(path)):
        assert log["district"].tolist() == ["A", "A", "B", ""]
        np.testing.assert_array_equal(log["speed_kmh"], table["speed_kmh"].round(3))

    lines = path.read_text().splitlines()  # a logger's own columns: numbers and free text
    lines[0] += ",bus_id,note"
    lines[1:] = [f'{line},{k},"stop, then go"' for k, line in enumerate(lines[1:])]
    path.write_text("\n".join(lines) + "\n")
    log = read_drive_log(path)
    assert log["bus_id"].tolist() == [0.0, 1.0, 2.0, 3.0]
    assert log["note"].tolist() == ["stop, then go"] * n
