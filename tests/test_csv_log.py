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
