"""bench/bench_estimator.py: the Kalman-corrected TECM against the physics truth on physics
the cell file was not identified on (estimator.json: the test drives, never tuned on;
estimator-tune.json: the drives the settings were chosen on). The bench prints the same
tables. Reads only the fields it names: a report's extra fields are left alone."""

from __future__ import annotations

from .fmt import Json, Row, blocks, g, num, percent, share, table, yes

CASES = ("a", "b", "c", "d")
CASE_NAMES = {
    "a": "identified cell",
    "b": "bundled cell (wrong)",
    "c": "(a) mis-set",
    "d": "(a), realistic sensor",
}


def missed(drive: Json, case: str | None = None) -> list[str]:
    """The targets a drive missed (of one case, its prefix taken off, when given)."""
    names = [k for k, ok in drive["checks"].items() if not ok]
    if case is None:
        return names
    return [k.split("_", 1)[1] for k in names if k.startswith(f"{case}_")]


def sigma_figure(check: Json) -> str:
    """Ticks beyond 3 sigma and the median |error| / sigma of one trace."""
    return f"{percent(check['beyond_3_sigma'])} %, {num(check['median_abs_z'])}"


def compact_table(drives: Json) -> str:
    """Per drive: each case's RMSE (estimate / open loop / sensor), the worst sigma figures
    over the four cases, the targets missed."""
    rows = []
    for name, r in drives.items():
        cells = [
            f"**{num(t['estimate']['rmse'], 3)}** / {num(t['open_loop']['rmse'], 3)} / "
            f"{num(t['sensor']['rmse'], 3)}"
            for t in (r[c]["temperature_k"] for c in CASES)
        ]
        worst = {
            (what, key): max(r[c][what]["estimate_sigma_check"][key] for c in CASES)
            for what in ("temperature_k", "soc_pct")
            for key in ("beyond_3_sigma", "median_abs_z")
        }
        rows.append([
            name, *cells,
            f"{percent(worst['temperature_k', 'beyond_3_sigma'])} / "
            f"{percent(worst['soc_pct', 'beyond_3_sigma'])} %",
            f"{num(worst['temperature_k', 'median_abs_z'])} / "
            f"{num(worst['soc_pct', 'median_abs_z'])}",
            ", ".join(missed(r)) or "-",
        ])  # fmt: skip
    head = [
        "drive", "a: est / open loop / sensor [K]", "b", "c", "d",
        "beyond 3 sigma, worst case: T / SOC", "median abs(e)/sigma, worst: T / SOC", "missed",
    ]  # fmt: skip
    return table(head, rows)


def case_table(drives: Json) -> str:
    """Every case of every drive: RMSE (max), sigma figures, learned factors, targets missed."""
    rows = []
    for name, r in drives.items():
        for case in CASES:
            t, s, e = r[case]["temperature_k"], r[case]["soc_pct"], r[case]["end"]
            rows.append([
                name if case == "a" else "", case,
                *(f"{num(t[k]['rmse'], 3)} ({num(t[k]['max'], 3)})"
                  for k in ("sensor", "open_loop")),
                f"**{num(t['estimate']['rmse'], 3)}** ({num(t['estimate']['max'], 3)})",
                sigma_figure(t["estimate_sigma_check"]), sigma_figure(s["estimate_sigma_check"]),
                ", ".join(num(e[k]) for k in ("r_scale", "cooling_scale", "heat_scale")),
                ", ".join(missed(r, case)) or "-",
            ])  # fmt: skip
    head = [
        "drive", "case", "sensor RMSE (max)", "open loop RMSE (max)", "estimate RMSE (max)",
        "T beyond 3 sigma, median abs(e)/sigma", "SOC beyond 3 sigma, median",
        "r, c, h at end", "targets missed",
    ]  # fmt: skip
    return blocks("Every case of every drive:", table(head, rows))


def pooled_table(data: Json) -> str:
    """Per case, all drives: not worse than the best source, the sigma figures."""
    rows = [
        [f"{case}: {CASE_NAMES.get(case, case)}",
         f"{p['not_worse_than_best_source']} of {p['drives']}",
         f"{p['worst_excess_over_best_source_k']:+.3f}",
         f"{percent(p['temp_beyond_3_sigma_pooled'], 2)} / "
         f"{percent(p['temp_beyond_3_sigma_worst'])} %", num(p["temp_median_z_worst"]),
         f"{percent(p['soc_beyond_3_sigma_pooled'], 2)} / "
         f"{percent(p['soc_beyond_3_sigma_worst'])} %", num(p["soc_median_z_worst"])]
        for case, p in data["pooled"].items()
    ]  # fmt: skip
    slack = g(data["targets"]["best_source_slack_k"])
    head = [
        "case", f"drives not worse than min(open loop, sensor) + {slack} K", "worst excess [K]",
        "T beyond 3 sigma: pooled / worst drive", "worst median abs(e)/sigma",
        "SOC beyond 3 sigma: pooled / worst", "worst median",
    ]  # fmt: skip
    return table(head, rows)


def limit_table(drives: Json) -> str:
    """Cooled drives, case c: the hA factors the readings allow and the unbeatable RMSE."""
    rows = []
    for name, r in drives.items():
        lim = r.get("c_sensor_limit")
        if lim is None:
            continue
        lo, hi = lim["consistent_factor_range"]
        more = " or more" if lim["range_reaches_grid_end"] else ""
        rows.append([
            name, f"{num(lo)}-{num(hi)}{more}", num(lim["margin_k"], 3),
            num(lim["minimax_rmse_k"], 3), num(r["c"]["temperature_k"]["estimate"]["rmse"], 3),
            f"{percent(r['c_r_ratio_max_dev'], 2)} %",
        ])  # fmt: skip
    if not rows:
        return ""
    head = [
        "cooled drive, case c", "hA factors that explain every 1 degC reading", "margin [K]",
        "RMSE no estimator can beat for all of them [K]", "estimate [K]", "r ratio dev",
    ]  # fmt: skip
    return table(head, rows)


def cost_table(cost: Json) -> str:
    """The filter's cost per tick beside one `Tecm.step` and filterpy's looped UKF."""
    rows = [
        ["estimator predict + update (case a, all ticks)",
         f"{cost['estimator_median_us']:.0f} (p90 {cost['estimator_p90_us']:.0f})"],
        ["one `Tecm.step`, same run",
         f"{num(cost['tecm_step_us'], 1)} (ratio {num(cost['ratio_to_tecm_step'], 1)})"],
        ["filterpy's looped `UnscentedKalmanFilter`, same model",
         f"{cost['filterpy_ukf_loop_us']:.0f}"],
    ]  # fmt: skip
    load = " / ".join(g(x) for x in cost.get("load_average", []))
    return blocks(table(["cost per tick", "median [us]"], rows), f"Load average {load or '-'}.")


def markdown(data: Json) -> str:
    """Every table of one bench run."""
    drives = data["drives"]
    return blocks(
        f"`{data['command'].strip()}` on `{data['data']}`, split(s) "
        f"{', '.join(data['splits'])}: {len(drives)} drives. 1 degC sensor but in case d. "
        "RMSE (max) in K against the physics truth; sigma checks per drive (a Gaussian's: "
        f"0.27 %, 0.67). Every target holds on every drive: {yes(data['all_hold'])}.",
        compact_table(drives), pooled_table(data), limit_table(drives), cost_table(data["cost"]),
        case_table(drives),
    )  # fmt: skip


def headline(data: Json) -> list[Row]:
    """Never worse than the best source, the honest sigma, every target, the cost."""
    drives, t, p = data["drives"], data["targets"], data["pooled"]
    where = f"{len(drives)} test drives of 3 physics the cell was not identified on, cases a-d"
    worse = [d["checks"][f"{c}_not_worse_than_best_source"] for d in drives.values() for c in CASES]
    beyond = [d["checks"][f"{c}_temp_beyond_3_sigma"] for d in drives.values() for c in CASES]
    worst3 = max(q["temp_beyond_3_sigma_worst"] for q in p.values())
    cost = data["cost"]
    return [
        (f"estimate RMSE <= min(open loop, sensor) + {g(t['best_source_slack_k'])} K, {where}",
         f"worst excess {max(q['worst_excess_over_best_source_k'] for q in p.values()):+.3f} K",
         "every drive and case", f"{share(worse)} drive-cases"),
        ("estimator temperature ticks beyond 3 sigma, same drives",
         f"pooled <= {percent(max(q['temp_beyond_3_sigma_pooled'] for q in p.values()), 2)} %, "
         f"worst drive {percent(worst3)} %", f"<= {percent(t['beyond_3_sigma'], 0)} % per drive",
         f"{share(beyond)} drive-cases"),
        ("estimator: drives on which every target holds in all four cases, same drives",
         f"{share(all(d['checks'].values()) for d in drives.values())} drives",
         "every drive", yes(all(all(d["checks"].values()) for d in drives.values()))),
        ("estimator cost per tick (predict + update)",
         f"{cost['estimator_median_us']:.0f} us median, {num(cost['ratio_to_tecm_step'], 1)}x "
         "one `Tecm.step`", f"<= {g(t['cost_ratio_to_tecm_step'])}x",
         yes(cost["ratio_to_tecm_step"] <= t["cost_ratio_to_tecm_step"])),
    ]  # fmt: skip
