"""`packtherm styles` on the paper's table and on synthetic drives with hard/soft driving."""

import csv
import json

import numpy as np
import pytest

from packtherm.deploy import bundled
from packtherm.drivers.csv_log import DRIVE_COLUMNS, write_drive_log
from packtherm.models.style.features import FEATURE_NAMES, aggressive_mask, behaviour_features
from packtherm.models.style.pca import principal_components
from packtherm.service.cli import main

PAPER_TABLE = bundled("examples/paper-driver-table.csv")
REPORT_KEYS = {
    "features", "eigenvalues", "variance_pct", "cumulative_pct", "loadings", "kmo",
    "kmo_per_variable", "bartlett_chi2", "bartlett_df", "bartlett_p", "n_components_kaiser",
}  # fmt: skip
# District: (cruise speed km/h, idle time per stop s), like the paper's suburb/urban/centre.
DISTRICTS = {"A": (45.0, 15), "B": (30.0, 35), "C": (20.0, 60)}


def _drive(accel_mps2, seed, districts=DISTRICTS, stops=6):
    """A 1 Hz stop-and-go drive: idle, ramp up at ~accel, cruise, ramp down at ~accel."""
    rng = np.random.default_rng(seed)
    speed, labels = [], []
    for name, (cruise_kmh, idle_s) in districts.items():
        for _ in range(stops):
            v = cruise_kmh * rng.uniform(0.8, 1.2) / 3.6
            up = np.arange(0.0, v, accel_mps2 * rng.uniform(0.8, 1.2))
            down = np.arange(v, 0.0, -accel_mps2 * rng.uniform(0.8, 1.2))
            cruise = v + 0.3 * np.sin(np.arange(int(rng.uniform(20, 60))) / 5)
            idle = np.zeros(int(idle_s * rng.uniform(0.6, 1.4)))
            part = np.concatenate([idle, up, cruise, down])
            speed.append(part)
            labels += [name] * part.size
    v_mps = np.concatenate(speed)
    accel = np.diff(v_mps, prepend=0.0) + rng.normal(0, 0.03, v_mps.size)
    return {"time_s": np.arange(v_mps.size, dtype=float), "speed_kmh": 3.6 * v_mps,
            "accel_mps2": accel, "district": np.array(labels)}  # fmt: skip


def _write_with_districts(path, drive):
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time_s", "speed_kmh", "accel_mps2", "district"])
        for row in zip(
            drive["time_s"], drive["speed_kmh"], drive["accel_mps2"], drive["district"], strict=True
        ):
            w.writerow([f"{row[0]:.1f}", f"{row[1]:.4f}", f"{row[2]:.5f}", row[3]])


def _read_csv_rows(path):
    with path.open() as f:
        return list(csv.DictReader(f))


def _run(capsys, *argv):
    rc = main(["styles", *map(str, argv)])
    return rc, capsys.readouterr()


def test_paper_table_report(tmp_path, capsys):
    rc, io = _run(capsys, "--table", PAPER_TABLE, "--out", tmp_path)
    assert rc == 0, io.err
    report = json.loads((tmp_path / "report.json").read_text())
    assert set(report) == REPORT_KEYS
    rows = _read_csv_rows(PAPER_TABLE)
    x = np.array([[float(r[c]) for c in FEATURE_NAMES] for r in rows])
    want = principal_components(x, FEATURE_NAMES)
    np.testing.assert_allclose(report["eigenvalues"], want.eigenvalues, atol=1e-9)
    np.testing.assert_allclose(report["cumulative_pct"], want.cumulative_pct, atol=1e-9)
    assert report["kmo"] == pytest.approx(want.kmo)
    assert report["bartlett_chi2"] == pytest.approx(want.bartlett_chi2)
    assert report["bartlett_df"] == 21 and report["n_components_kaiser"] == want.n_components_kaiser
    np.testing.assert_allclose([report["loadings"][n] for n in FEATURE_NAMES], want.loadings)
    assert [(f["driver"], f["district"]) for f in report["features"]] == [
        (r["driver"], r["district"]) for r in rows
    ]
    md = (tmp_path / "report.md").read_text()
    for title in ("Table 4. Speed", "Table 7. Idle ratio", "(Table 8)", "(Table 9)", "(Table 10)"):
        assert title in md
    assert f"| KMO Measure of Sampling Adequacy | | {want.kmo:.3f} |" in md
    assert "| Max. acceleration/(m/s^2) | A | 2.00 | 1.53 | 2.71 | 2.01 |" in md  # Table 5 row
    for png in ("scree.png", "biplot.png"):
        assert (tmp_path / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (tmp_path / "style-timeline.png").exists()  # no drive logs, no timeline


def test_hard_drivers_score_higher_on_the_acceleration_component(tmp_path, capsys):
    styles = {"hard1": 1.8, "hard2": 1.5, "soft1": 0.6, "soft2": 0.7}
    drives = {}
    for seed, (name, accel) in enumerate(styles.items()):
        drives[name] = _drive(accel, seed)
        _write_with_districts(tmp_path / f"{name}.csv", drives[name])
    logs = [tmp_path / f"{n}.csv" for n in styles]
    rc, io = _run(capsys, *logs, "--segments", "district", "--out", tmp_path / "out")
    assert rc == 0, io.err
    out = tmp_path / "out"
    report = json.loads((out / "report.json").read_text())
    assert set(report) == REPORT_KEYS
    assert [(f["driver"], f["district"]) for f in report["features"]] == [
        (n, d) for n in styles for d in DISTRICTS
    ]
    for f in report["features"]:  # equal to the batch features of the generated samples
        d = drives[f["driver"]]
        sel = d["district"] == f["district"]
        want = behaviour_features(d["speed_kmh"][sel], d["accel_mps2"][sel])
        for n in FEATURE_NAMES:
            assert f[n] == pytest.approx(want[n], abs=1e-4)  # the CSV holds 4-5 decimals
    # The acceleration component: the one mean acceleration loads on most, oriented +.
    x = np.array([[f[n] for n in FEATURE_NAMES] for f in report["features"]])
    pca = principal_components(x, FEATURE_NAMES)
    k, sign = pca.component_of("mean_accel_mps2")
    assert report["loadings"]["mean_accel_mps2"][k] * sign > 0.7
    score = pca.scores(x)[:, k] * sign
    per_driver = {n: score[3 * i : 3 * i + 3].mean() for i, n in enumerate(styles)}
    assert min(per_driver["hard1"], per_driver["hard2"]) > max(
        per_driver["soft1"], per_driver["soft2"]
    )
    md = (out / "report.md").read_text()
    for name in styles:
        share = aggressive_mask(drives[name]["accel_mps2"]).mean()
        assert f"| {name} | {drives[name]['time_s'].size} |" in md and f"| {share:.3f} |" in md
    assert (out / "style-timeline.png").read_bytes()[:4] == b"\x89PNG"
    # features.csv round trip: the same analysis from the table.
    rc, io = _run(capsys, "--table", out / "features.csv", "--out", tmp_path / "again")
    assert rc == 0, io.err
    again = json.loads((tmp_path / "again" / "report.json").read_text())
    np.testing.assert_allclose(again["eigenvalues"], report["eigenvalues"], atol=1e-6)


def test_whole_drive_logs_are_one_row_each(tmp_path, capsys):
    logs = []
    for i in range(9):
        d = _drive(0.5 + 0.2 * i, seed=10 + i, districts={"A": DISTRICTS["A"]}, stops=3)
        n = d["time_s"].size
        log = {c: np.zeros(n) for c in DRIVE_COLUMNS} | {
            c: d[c] for c in ("time_s", "speed_kmh", "accel_mps2")
        }
        logs.append(tmp_path / f"drive{i}.csv")
        write_drive_log(logs[-1], log)
    rc, io = _run(capsys, *logs, "--vehicle", "car", "--out", tmp_path / "out")
    assert rc == 0, io.err
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert [f["driver"] for f in report["features"]] == [f"drive{i}" for i in range(9)]
    assert {f["district"] for f in report["features"]} == {"all"}
    assert (
        "Aggressive: acceleration >= 2 m/s^2 or <= -2 m/s^2"
        in (tmp_path / "out" / "report.md").read_text()
    )
    assert "9 rows: KMO" in io.out


def _bad_inputs(tmp_path):
    good = tmp_path / "good.csv"
    _write_with_districts(good, _drive(1.0, 0))
    text = good.read_text().splitlines()
    bad_number = tmp_path / "bad_number.csv"
    bad_number.write_text("\n".join([*text[:4], text[4].replace(",", ",x", 1), *text[5:]]) + "\n")
    plain = tmp_path / "plain.csv"
    plain.write_text("\n".join(",".join(r.split(",")[:3]) for r in text) + "\n")
    no_accel = tmp_path / "no_accel.csv"
    no_accel.write_text("time_s,speed_kmh\n0,1\n1,2\n")
    negative = tmp_path / "negative.csv"
    negative.write_text("time_s,speed_kmh,accel_mps2\n0,1,0\n1,-2,0\n")
    table = tmp_path / "table.csv"
    rows = PAPER_TABLE.read_text().splitlines()
    table.write_text("\n".join([rows[0], rows[1], rows[2].rsplit(",", 1)[0] + ",abc", *rows[3:]]))
    return [
        ((), "drive logs (DRIVE.csv ...) or --table"),
        ((good, "--table", PAPER_TABLE), "exactly one"),
        ((plain,), "PCA: PCA of 7 variables needs at least 8 rows"),
        ((good,), "needs at least 8 rows (samples), got 1"),  # an unused text column: no error
        ((good, "--segments", "district"), "needs at least 8 rows"),
        ((good, "--segments", "zone"), "missing column(s) zone (columns: time_s,"),
        ((bad_number, "--segments", "district"), f"{bad_number}: row 5, column speed_kmh: not a number"),
        ((no_accel,), "missing column(s) accel_mps2"),
        ((negative,), f"{negative}: row 3, column speed_kmh: negative speed"),
        (("--table", table), f"{table}: row 3, column idle_ratio: not a number ('abc')"),
        (("--table", PAPER_TABLE, "--segments", "x"), "--segments applies to drive logs"),
        ((good, "--threshold", "-1"), "threshold must be > 0"),
    ]  # fmt: skip


def test_bad_input_gives_one_clear_line(tmp_path, capsys):
    for args, message in _bad_inputs(tmp_path):
        rc, io = _run(capsys, *args, "--out", tmp_path / "out")
        assert rc == 2, (args, io.err)
        assert io.err.count("\n") == 1 and io.err.startswith("packtherm styles: error: "), io.err
        assert message in io.err, io.err
        assert "/tmp" not in io.err.replace(str(tmp_path), "")  # no temporary-copy paths


def test_the_former_command_name_still_works_and_says_so(tmp_path, capsys):
    rc = main(["drivers", "--table", str(PAPER_TABLE), "--out", str(tmp_path)])
    io = capsys.readouterr()
    assert rc == 0 and (tmp_path / "report.json").is_file()
    assert "'packtherm drivers' is now 'packtherm styles'" in io.err
