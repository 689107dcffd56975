"""bench/bench_accuracy.py: the identified TECM against the physics cell on the reference
drives (accuracy.json: packtherm's protocol and the other HPPC protocols; accuracy-ocv-test.json:
identified with OCV tests as well)."""

from __future__ import annotations

from .fmt import Json, Row, blocks, g, milli, num, share, table, yes

OWN_PROTOCOL = "packtherm"  # the bench's DEFAULT_VARIANT: what --install-cell installs
DRIVE_HEAD = [
    "drive", "cycle", "pack, hA [W/K]", "V MAE [mV]", "V RMSE [mV]", "V max [mV]",
    "T max err [K]", "T rise [K]", "on target",
]  # fmt: skip
MISSED_RULE = (
    "temperature max error within the rule of `models.cell.accuracy.missed_targets` (its "
    'limits are not in the JSON); "on target" is the bench\'s verdict on all of them'
)


def voltage_targets(targets: Json) -> str:
    """The voltage targets as the JSON records them."""
    return (
        f"cell voltage MAE <= {g(targets['voltage_mae_v'] * 1e3)} mV, RMSE <= "
        f"{g(targets['voltage_rmse_v'] * 1e3)} mV, max <= "
        f"{g(targets['voltage_max_abs_v'] * 1e3)} mV"
    )


def drive_cycle(about: Json | None) -> str:
    """How a drive was made: cycle and driver, route scale and terminus charge if set."""
    if about is None:
        return "-"
    parts = [f"{about['cycle']}, {about['driver']} driver"]
    if about.get("route_scale", 1.0) != 1.0:
        parts.append(f"route x{g(about['route_scale'])}")
    if about.get("charging_s"):
        parts.append(f"{g(about['charging_s'])} s charge")
    return ", ".join(parts)


def drive_table(drives: Json, about: Json) -> str:
    """Per drive: how it was made (if the JSON says), the errors, the verdict."""
    rows = [
        [name, drive_cycle(about.get(name)), f"{r['pack']}, {g(r['cooling_w_per_k'])}",
         milli(r["voltage_mae_v"]), milli(r["voltage_rmse_v"]), milli(r["voltage_max_abs_v"]),
         num(r["temp_max_abs_k"], 3), num(r["temp_rise_k"]), yes(r["pass"])]
        for name, r in drives.items()
    ]  # fmt: skip
    if not about:
        return table([DRIVE_HEAD[0], *DRIVE_HEAD[2:]], [[r[0], *r[2:]] for r in rows])
    return table(DRIVE_HEAD, rows)


def temperature(key: str) -> str:
    """An `ocv_vs_physics` key ('15c') as a temperature."""
    return f"{key.removesuffix('c')} degC"


def ocv_table(ocv: Json) -> str:
    """Identified OCV minus the physics cell's, per tested temperature."""
    rows = [
        [temperature(t), milli(o["mean_abs_v"]), milli(o["max_abs_v"]), milli(o["mean_abs_45_90_v"]),
         milli(o["max_abs_45_90_v"])]
        for t, o in ocv.items()
    ]  # fmt: skip
    head = [
        "temperature",
        "mean [mV]",
        "max [mV]",
        "mean, SOC 45-90 % [mV]",
        "max, SOC 45-90 % [mV]",
    ]
    return table(head, rows)


def reference_drives(data: Json) -> str:
    """Section: packtherm's protocol's identified cell on the reference drives."""
    own = data["variants"][OWN_PROTOCOL]
    ambients = "/".join(g(a) for a in data["ambients_c"])
    caption = (
        f"`python bench/bench_accuracy.py`: the `{OWN_PROTOCOL}` HPPC protocol run on the "
        f"physics cell (PyBaMM DFN) at {ambients} degC in a "
        f"{g(own['chamber_w_per_k'])} W/K chamber and identified by `packtherm identify`; the "
        f"identified TECM (`{data['cell']}` in the bench's work directory) against the physics "
        f"cell on the bench's {len(data['drives'])} reference drives (each drive's pack current "
        "run through the physics cell). `--install-cell` makes this cell the bundled "
        "`deploy/cells/lfp-20ah.yaml`; the bundled file is the one measured here only if the "
        f"run that wrote this JSON installed it. Targets: {voltage_targets(data['targets'])}; "
        f"{MISSED_RULE}. The protocol: {own['about']}."
    )
    ocv = (
        "The identified OCV against the physics cell's own (its electrodes' OCPs at rest), "
        "absolute difference over SOC 0.2-0.95 and over 45-90 % (a drive from SOC 0.9):"
    )
    return blocks(
        caption, drive_table(data["drives"], data["drives_about"]), ocv,
        ocv_table(own["ocv_vs_physics"]),
    )  # fmt: skip


def worst(drives: Json, key: str) -> float:
    """The largest value of one metric over the drives."""
    return max(r[key] for r in drives.values())


def protocol_row(name: str, v: Json) -> list[str]:
    """One protocol: chamber, identify time, the worst drive per metric, drives on target."""
    drives = v["drives"]
    mean_mae = sum(r["voltage_mae_v"] for r in drives.values()) / len(drives)
    return [
        name, "held out" if v["held_out"] else "tuned", g(v["chamber_w_per_k"]),
        num(v["identify_timing"].get("total_s"), 0), milli(worst(drives, "voltage_mae_v")),
        milli(worst(drives, "voltage_rmse_v")), milli(worst(drives, "voltage_max_abs_v")),
        milli(mean_mae), num(worst(drives, "temp_max_abs_k"), 3),
        share(r["pass"] for r in drives.values()),
    ]  # fmt: skip


def summary_row(name: str, rec: Json) -> list[str]:
    """One drive: packtherm's protocol, the worst tuned protocol, the held-out one."""
    cells = [name]
    for col in (OWN_PROTOCOL, "worst_tuned", "held-out"):
        r = rec.get(col)
        cells.append(
            "-" if r is None else " / ".join(
                milli(r[k]) for k in ("voltage_mae_v", "voltage_rmse_v", "voltage_max_abs_v")
            )
        )  # fmt: skip
    cells.append(rec.get("worst_tuned", {}).get("voltage_mae_v_variant", "-"))
    return cells


def ocv_by_protocol(variants: Json) -> str:
    """Per protocol and temperature: mean / max |identified - physics OCV|, SOC 0.2-0.95."""
    temps = list(next(iter(variants.values()))["ocv_vs_physics"])
    rows = [
        [name, *(f"{milli(o['mean_abs_v'])} / {milli(o['max_abs_v'])}"
                 for o in v["ocv_vs_physics"].values())]
        for name, v in variants.items()
    ]  # fmt: skip
    return table(["protocol", *(f"{temperature(t)}: mean / max [mV]" for t in temps)], rows)


def protocols(data: Json) -> str:
    """Section: every HPPC protocol variant's identified cell on the reference drives."""
    variants = data["variants"]
    on_target = [r["pass"] for v in variants.values() for r in v["drives"].values()]
    processes = sorted({str(v["identify_timing"].get("processes", "-")) for v in variants.values()})
    caption = (
        f"`python bench/bench_accuracy.py`: `identify` as of the run on {len(variants)} HPPC "
        "protocols (`models/protocols/hppc_variants.py`, listed below), each run on the physics "
        f"cell at {'/'.join(g(a) for a in data['ambients_c'])} degC in its own chamber; each "
        f"identified cell on the same {len(data['drives_about'])} reference drives. `held-out` "
        f"was kept out of every choice. Targets: {voltage_targets(data['targets'])}; "
        f"{MISSED_RULE}. Worst drive per metric; identify [s] is identify's own time for the "
        f"{len(data['ambients_c'])} logs ({'/'.join(processes)} "
        "processes). "
        f"Drives on target over all protocols: {share(on_target)}."
    )
    head = [
        "protocol", "role", "chamber hA [W/K]", "identify [s]", "V MAE [mV]", "V RMSE [mV]",
        "V max [mV]", "mean MAE [mV]", "T max err [K]", "drives on target",
    ]  # fmt: skip
    per_drive = table(
        ["drive", f"{OWN_PROTOCOL}: MAE / RMSE / max [mV]", "worst tuned: MAE / RMSE / max [mV]",
         "held-out: MAE / RMSE / max [mV]", "worst tuned MAE from"],
        [summary_row(name, rec) for name, rec in data["summary"].items()],
    )  # fmt: skip
    about = "\n".join(f"- `{name}`: {v['about']}" for name, v in variants.items())
    return blocks(
        caption, table(head, [protocol_row(n, v) for n, v in variants.items()]),
        "Per drive, packtherm's protocol beside the worst of the tuned protocols (each metric "
        "on its own) and the held-out one:", per_drive,
        "Identified OCV minus the physics cell's, SOC 0.2-0.95:", ocv_by_protocol(variants),
        "The protocols:", about,
    )  # fmt: skip


def ocv_test(data: Json) -> str:
    """Section: packtherm's protocol identified with C/20 OCV tests as well."""
    caption = (
        "`python bench/bench_accuracy.py --ocv-test`: packtherm's protocol identified with slow "
        "pseudo-OCV tests of the physics cell at each ambient as well (`packtherm reference "
        "ocv`, `packtherm identify --ocv-test`), on the reference drives. Targets "
        f"as this JSON records them: {voltage_targets(data['targets'])}; {MISSED_RULE}."
    )
    return blocks(caption, drive_table(data["drives"], data.get("drives_about", {})))


def headline(data: Json) -> list[Row]:
    """The identified cell's worst voltage error on the reference drives."""
    drives, t = data["drives"], data["targets"]
    mean_mae = sum(r["voltage_mae_v"] for r in drives.values()) / len(drives)
    measured = (
        f"MAE {milli(worst(drives, 'voltage_mae_v'))} mV worst (mean {milli(mean_mae)}), "
        f"max {milli(worst(drives, 'voltage_max_abs_v'))} mV"
    )
    target = f"MAE <= {g(t['voltage_mae_v'] * 1e3)} mV, max <= {g(t['voltage_max_abs_v'] * 1e3)} mV"
    figure = (
        f"cell voltage vs the physics cell, `{OWN_PROTOCOL}` HPPC protocol, {len(drives)} drives"
    )
    return [(figure, measured, target, f"{share(r['pass'] for r in drives.values())} drives")]
