"""bench/bench_estimator.py: the Kalman-corrected TECM against the physics truth
(estimator.json: the test drives; estimator-q025.json: a finer sensor; estimator-trainval.json:
the drives its settings were tuned on). Reads only the fields it names: a report's extra
fields are left alone."""

from __future__ import annotations

from .fmt import Json, Row, blocks, g, grouped, num, percent, share, table, yes

CASES = {
    "nominal": "nominal",
    "misset": "mis-set cell",
    "real_nominal": "realistic sensor",
    "real_misset": "realistic sensor, mis-set cell",
    "noisy_nominal": "noisy sensor",
    "noisy_misset": "noisy sensor, mis-set cell",
    "noisy_nominal_edge": "noisy sensor, edge update throughout",
    "soc_bms": "SOC start off, with the BMS SOC",
    "soc_voltage": "SOC start off, voltage only",
}
TEMPERATURE_CASES = tuple(CASES)[:7]


def example_drive(drives: Json) -> tuple[str, Json]:
    """A cooled drive (its mis-set case shows every factor), else the first."""
    cooled = [(n, r) for n, r in drives.items() if r["cooling_w_per_k"] > 0]
    return (cooled or list(drives.items()))[0]


def sensor_text(s: Json) -> str:
    """step / noise / lag / offset of a simulated sensor."""
    return " / ".join(g(s[k]) for k in ("step_k", "noise_k", "lag_s", "offset_k"))


def case_table(drives: Json) -> str:
    """What each case changes: the sensor, the cell the estimator is given, the SOC start."""
    name, example = example_drive(drives)
    rows = []
    for case, label in CASES.items():
        if case not in example:
            continue
        c = example[case]
        p = c["perturb"]
        dropouts = ", ".join(f"{a:.0f}-{b:.0f} s" for a, b in c["sensor"]["dropouts_s"])
        rows.append([
            f"{label} (`{case}`)", sensor_text(c["sensor"]), dropouts or "-",
            f"x{g(p['r'])} / x{g(p['capacity'])} / x{g(p['cooling'])}", g(c["soc_start_error_pct"]),
        ])  # fmt: skip
    head = [
        "case", "sensor: step [degC] / noise [K] / lag [s] / offset [K]", "sensor dropouts",
        "cell given: r / capacity / cooling", "SOC start error [%]",
    ]  # fmt: skip
    return blocks(
        f"The cases, as run on {name} (a cooled drive; insulated drives keep their cooling):",
        table(head, rows),
    )


def flickers(drive: Json) -> str:
    """How often the noisy sensor's reading flickered on a drive."""
    return str(drive.get("noisy_nominal", {}).get("counters", {}).get("flickers", "-"))


def drive_table(drives: Json) -> str:
    """Per drive: pack, cooling, ambient, length, peak load, the learned resistance ratio."""
    rows = [
        [name, f"{r['pack']}, {g(r['cooling_w_per_k'])}", g(r["ambient_c"]),
         num(r["duration_s"] / 60, 0), num(r["peak_c_rate"], 1),
         percent(r["r_ratio_max_dev"], 2), flickers(r)]
        for name, r in drives.items()
    ]  # fmt: skip
    head = [
        "drive", "pack, hA [W/K]", "ambient [degC]", "length [min]", "peak [C]",
        "r ratio dev [%]", "noisy sensor flickers",
    ]  # fmt: skip
    return blocks(
        "r ratio dev = max over t >= 10 min of |(learned r, mis-set / nominal) x the mis-set "
        "factor - 1|.",
        table(head, rows),
    )


def error_cell(m: Json, digits: int, bold: bool = False) -> str:
    """RMSE (max) of one temperature trace."""
    rmse = num(m["rmse"], digits)
    return f"{f'**{rmse}**' if bold else rmse} ({num(m['max'], 3)})"


def temperature_table(drives: Json) -> str:
    """Per drive and case: sensor, open loop and estimate RMSE (max), the learned factors."""
    rows = []
    for name, r in drives.items():
        for case in TEMPERATURE_CASES:
            if case not in r:
                continue
            t, end = r[case]["temperature_k"], r[case]["end"]
            rows.append([
                name, CASES[case], error_cell(t["sensor"], 3), error_cell(t["open_loop"], 4),
                error_cell(t["estimate"], 4, bold=True), num(end["r_scale"], 3),
                num(end["cooling_scale"]),
            ])  # fmt: skip
    head = [
        "drive", "case", "sensor [K]", "open loop [K]", "estimate [K]", "learned r factor",
        "learned cooling factor",
    ]  # fmt: skip
    return blocks("Temperature RMSE (max) against the truth, in K:", table(head, rows))


def time_to(seconds: float | None) -> str:
    """Seconds until the SOC was within 1 % of the truth, or never."""
    text = num(seconds, 0)
    return "never" if text == "-" else text


def soc_table(drives: Json) -> str:
    """Per drive: SOC from a wrong start, with the BMS SOC and from the voltage alone."""
    rows = []
    for name, r in drives.items():
        b, v, path = r["soc_bms"]["soc_pct"], r["soc_voltage"]["soc_pct"], r["soc_voltage_path"]
        lo, hi = path["soc_true_range_pct"]
        rows.append([
            name, f"{time_to(b['time_to_1pct_s'])}, {num(b['max_error_after_60s'])} "
            f"({num(b['bms_max_error_after_60s'])})", f"{time_to(v['time_to_1pct_s'])}, "
            f"{num(path.get('err_10min_pct'))} / {num(path['err_end_pct'])}, {lo:.0f}-{hi:.0f}",
        ])  # fmt: skip
    head = [
        "drive", "BMS SOC: within 1 % after [s], max error after 60 s (the BMS's own) [%]",
        "voltage only: within 1 % after [s], error at 10 min / end [%], true SOC range [%]",
    ]  # fmt: skip
    return table(head, rows)


def limit_table(data: Json) -> str:
    """Cooled drives: the hA factors the mis-set run's readings allow, the unbeatable RMSE."""
    rows = []
    for name, r in data["drives"].items():
        lim = r.get("misset_sensor_limit")
        if lim is None:
            continue
        lo, hi = lim["consistent_factor_range"]
        more = " or more" if lim["range_reaches_grid_end"] else ""
        rows.append([
            name, f"{num(lo)}-{num(hi)}{more} ({g(lim['true_factor'])})",
            num(lim["minimax_rmse_k"], 3), num(r["misset"]["temperature_k"]["estimate"]["rmse"], 3),
        ])  # fmt: skip
    if not rows:
        return ""
    head = [
        "cooled drive, mis-set hA",
        f"hA factors that explain every {g(data['sensor_step_k'])} degC reading (true)",
        "RMSE no estimator can beat for all of them [K]", "the estimate [K]",
    ]  # fmt: skip
    return table(head, rows)


def sigma_table(calibration: Json) -> str:
    """Per case, all drives pooled: ticks beyond 2 and 3 sigma, median |error| / sigma."""
    rows = [
        [CASES.get(case, case), percent(c["beyond_2_sigma"]), percent(c["beyond_3_sigma"]),
         f"{num(c['median_abs_z_range'][0])}-{num(c['median_abs_z_range'][1])}"]
        for case, c in calibration.items()
    ]  # fmt: skip
    head = [
        "case",
        "ticks beyond 2 sigma [%]",
        "beyond 3 sigma [%]",
        "median abs(error) / sigma, per drive",
    ]
    return blocks(
        "Is the temperature's 1-sigma honest? Share of ticks whose error is beyond 2 and 3 of "
        "the estimate's own sigma, all drives pooled (a Gaussian's: 4.6 %, 0.27 %; median "
        "0.67):",
        table(head, rows),
    )


def targets_table(data: Json) -> str:
    """Per check of the bench: on how many drives it holds; the cost target."""
    counts: dict[str, list[bool]] = {}
    for checks in data["checks"].values():
        for key, ok in checks.items():
            counts.setdefault(key, []).append(ok)
    rows = [[f"`{key}`", share(flags)] for key, flags in counts.items()]
    cost, limit = data["cost"]["estimator_median_us"], data["targets"]["cost_median_us"]
    rows.append([f"cost median <= {g(limit)} us", yes(cost <= limit)])
    return blocks(
        "The bench's checks, drives on which each holds:", table(["check", "holds"], rows)
    )


def cost_table(cost: Json) -> str:
    """The filter's cost per tick beside a TECM step and filterpy's looped UKF."""
    rows = [
        [f"estimator predict + update ({grouped(cost['ticks'])} nominal ticks)",
         f"{cost['estimator_median_us']:.0f} (p90 {cost['estimator_p90_us']:.0f})"],
        ["one `Tecm.step`, same run", num(cost["tecm_step_us"], 1)],
        ["filterpy's looped `UnscentedKalmanFilter`, same model",
         f"{cost['filterpy_ukf_loop_us']:.0f}"],
    ]  # fmt: skip
    load = " / ".join(g(x) for x in cost.get("load_average", []))
    return blocks(
        f"Cost per tick: the estimator is {num(cost['ratio_to_tecm_step'], 1)}x one `Tecm.step` "
        f"(load average {load or '-'}):",
        table(["cost per tick", "median [us]"], rows),
    )


def caption(data: Json, what: str) -> str:
    """What was run on which drives, the targets, the command."""
    t = data["targets"]
    return (
        f"`{data['command']}`: the Kalman-corrected TECM and the open-loop TECM "
        f"(`packtherm estimate`'s replay) against the physics truth on the "
        f"{' and '.join(data['splits'])} drives of the reference-drive manifest "
        f"(`{data['drives_dir']}/manifest.json`, built by `tools/reference_drives.py`) and any "
        f"drives the command adds: {len(data['drives'])} drives, a "
        f"{g(data['sensor_step_k'])} degC sensor; {what} Targets: nominal RMSE <= "
        f"{g(t['nominal_rmse_k'])} K and max <= {g(t['nominal_max_k'])} K; mis-set RMSE <= "
        f"{g(t['misset_rmse_k'])} K and {g(t['misset_open_loop_ratio'])}x better than its open "
        "loop on the high-load drives; the learned resistance ratio within "
        f"{g(t['r_ratio_tolerance'] * 100)} %; with the BMS SOC within 1 % after "
        f"{g(t['soc_bms_1pct_s'])} s; predict + update <= {g(t['cost_median_us'])} us median."
    )


def tables(data: Json, what: str) -> str:
    """Every table the estimator bench's JSON supports."""
    drives = data["drives"]
    return blocks(
        caption(data, what), case_table(drives), drive_table(drives), temperature_table(drives),
        "SOC from a start off by the case's error:", soc_table(drives), limit_table(data),
        sigma_table(data["sigma_calibration"]), targets_table(data), cost_table(data["cost"]),
    )  # fmt: skip


def on_test_drives(data: Json) -> str:
    """Section: the held-out test drives (estimator.json)."""
    return tables(data, "every setting was tuned on the train and val drives only.")


def finer_sensor(data: Json) -> str:
    """Section: the same with a finer sensor (estimator-q025.json)."""
    return tables(data, "every case uses it but the realistic sensor, which has its own.")


def trainval(data: Json) -> str:
    """Section: the drives the settings were tuned on (estimator-trainval.json)."""
    return tables(data, "the drives every setting was chosen on.")


def headline(data: Json) -> list[Row]:
    """Nominal and mis-set temperature RMSE over the drives, and the cost per tick."""
    drives, t, cost = data["drives"], data["targets"], data["cost"]
    nominal = [r["nominal"]["temperature_k"]["estimate"] for r in drives.values()]
    misset = [r["misset"]["temperature_k"]["estimate"]["rmse"] for r in drives.values()]
    p = example_drive(drives)[1]["misset"]["perturb"]
    checks = data["checks"].values()
    where = f"{len(drives)} {' and '.join(data['splits'])} drives"
    return [
        (f"estimator temperature RMSE, nominal cell, {g(data['sensor_step_k'])} degC sensor, "
         f"{where}", f"worst {num(max(m['rmse'] for m in nominal), 3)} K (max error "
         f"{num(max(m['max'] for m in nominal), 3)} K)",
         f"RMSE <= {g(t['nominal_rmse_k'])} K, max <= {g(t['nominal_max_k'])} K",
         f"{share(c['nominal_rmse'] and c['nominal_max'] for c in checks)} drives"),
        (f"estimator temperature RMSE, mis-set cell (r x{g(p['r'])}, capacity "
         f"x{g(p['capacity'])}, cooling x{g(p['cooling'])} where cooled)",
         f"worst {num(max(misset), 3)} K", f"<= {g(t['misset_rmse_k'])} K",
         f"{share(c['misset_rmse'] for c in checks)} drives"),
        ("estimator cost per tick (predict + update)",
         f"{cost['estimator_median_us']:.0f} us median (p90 {cost['estimator_p90_us']:.0f} us)",
         f"median <= {g(t['cost_median_us'])} us",
         yes(cost["estimator_median_us"] <= t["cost_median_us"])),
    ]  # fmt: skip
