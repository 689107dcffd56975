"""bench/bench_forecast.py: the temperature forecast on the held-out test drives
(forecast.json)."""

from __future__ import annotations

from .fmt import Json, Row, blocks, grouped, milli, num, share, short_e, table, yes

PAPER_FORM = "narx-paper-form"
BASELINES = ("tecm-forward", "persistence", "trend", PAPER_FORM)
METRICS = (
    ("max abs error [K]", "max_abs_k", 3),
    ("mean abs error [K]", "mean_abs_k", 4),
    ("MSE [K^2]", "mse_k2", 5),
    ("skill", "skill", 3),
)
SKILL_CHECK = "onboard_skill_ge_"


def shipped(data: Json) -> str:
    """The shipped NARX's name, as the scores' keys carry it."""
    names = sorted({key.split("|")[0] for key in data["overall"]})
    return next(n for n in names if n not in BASELINES)


def columns(data: Json) -> list[tuple[str, str]]:
    """The forecasters compared, as (label, key of the scores)."""
    narx, onboard = shipped(data), data["onboard_scenario"]
    cols = [
        ("NARX oracle", f"{narx}|oracle"), ("TECM-forward oracle", "tecm-forward|oracle"),
        ("NARX onboard", f"{narx}|{onboard}"), ("TECM-forward onboard", f"tecm-forward|{onboard}"),
        ("paper-form NARX oracle", f"{PAPER_FORM}|oracle"), ("persistence", "persistence|-"),
        ("trend", "trend|-"),
    ]  # fmt: skip
    return [(label, key) for label, key in cols if key in data["overall"]]


def horizons(data: Json) -> list[str]:
    """The horizons scored, in s."""
    return list(next(iter(data["overall"].values())))


def pooled_table(data: Json, horizon: str) -> str:
    """All test drives pooled, one horizon: the paper's Table 12 form plus skill."""
    cols = columns(data)
    rows = [
        [label, *(num(data["overall"][key][horizon][metric], digits) for _, key in cols)]
        for label, metric, digits in METRICS
    ]
    rows.append([
        "forecast time, median [s]",
        *(short_e(data["overall"][key][horizon]["compute_s_median"]) for _, key in cols),
    ])  # fmt: skip
    return blocks(
        f"All test drives pooled, {horizon} s ahead:", table(["", *(c for c, _ in cols)], rows)
    )


def error_triple(m: Json, skill: bool = True) -> str:
    """MSE / max (/ skill) of one forecaster on one drive."""
    parts = [short_e(m["mse_k2"]), num(m["max_abs_k"], 3)]
    return " / ".join([*parts, num(m["skill"], 3)] if skill else parts)


def drive_table(data: Json, horizon: str) -> str:
    """Per test drive, one horizon: the NARX with the true and the onboard inputs, the
    baselines, and the onboard scenario that would have been best there."""
    narx, onboard = shipped(data), data["onboard_scenario"]
    best = data.get("best_onboard", {})
    rows = []
    for name, d in data["drives"].items():
        s = {key: v[horizon] for key, v in d["scores"].items()}
        rows.append([
            name, f"{d['pack']}, {d['cooling_w_per_k']:g}", num(d["rise_k"]), str(d["origins"]),
            error_triple(s[f"{narx}|oracle"]), error_triple(s[f"{narx}|{onboard}"]),
            error_triple(s["persistence|-"], skill=False), error_triple(s["trend|-"], skill=False),
            best.get(name, "-"),
        ])  # fmt: skip
    head = [
        "drive", "pack, hA [W/K]", "rise [K]", "forecasts",
        "NARX oracle: MSE [K^2] / max [K] / skill", "NARX onboard: MSE / max / skill",
        "persistence: MSE / max", "trend: MSE / max", "best onboard scenario",
    ]  # fmt: skip
    return blocks(f"Per test drive, {horizon} s ahead:", table(head, rows))


def checks_table(data: Json) -> str:
    """Per check of the bench: the drives it applies to and holds on; the global checks."""
    counts: dict[str, list[bool]] = {}
    for checks in data["targets"]["drives"].values():
        for key, ok in checks.items():
            counts.setdefault(key, []).append(ok)
    rows = [[f"`{key}`", share(flags)] for key, flags in counts.items()]
    rows += [[f"`{key}`", yes(ok)] for key, ok in data["targets"].items() if isinstance(ok, bool)]
    return blocks(
        "The bench's checks (thresholds in their names), drives each applies to and holds on:",
        table(["check", "holds"], rows),
    )


def training_table(data: Json) -> str:
    """Training time and reproducibility, and the cost of one forecast."""
    t, cost = data["training"], data["cost_s_median"]
    full, ten, paper = (
        t["shipped_recipe_full_train"],
        t["shipped_recipe_10h_stride1"],
        t["paper_form"],
    )
    narx, onboard = shipped(data), data["onboard_scenario"]
    loops = data.get("closed_loop_s_median", {})
    rows = [
        [f"train the shipped recipe on the whole train split ({num(full['hours'], 1)} h)",
         f"{num(full['wall_s'], 1)} s (weights against the shipped file: max difference "
         f"{full['max_weight_diff_to_shipped']:g})"],
        [f"the same recipe on {num(ten['hours'], 1)} h at every sample ({ten['drives']} drives)",
         f"{num(ten['wall_s'], 1)} s"],
        ["train the paper-form NARX", f"{num(paper['wall_s'], 1)} s"],
        ["one forecast, NARX onboard / oracle (median)",
         f"{milli(cost[f'{narx}|{onboard}'], 3)} / {milli(cost[f'{narx}|oracle'], 3)} ms"],
        ["one forecast, TECM-forward oracle (the baseline)",
         f"{milli(data['baseline']['tecm-forward|oracle'], 3)} ms"],
        *([f"{key}, median", f"{milli(s, 3)} ms"] for key, s in loops.items()),
    ]  # fmt: skip
    return blocks("Training and cost:", table(["", "measured"], rows))


def forecast(data: Json) -> str:
    """Section: the forecasters against the truth on the test drives."""
    hs = horizons(data)
    n = next(iter(data["overall"].values()))[hs[-1]]["forecasts"]
    caption = (
        "`python bench/bench_forecast.py` (needs the reference-drive set: `make "
        f"training-data`): the shipped NARX (`{data['model']}`, `{shipped(data)}`), the "
        "paper-form NARX, TECM-forward, persistence and trend on the "
        f"{len(data['drives'])} test drives of the reference set, {' and '.join(hs)} s ahead "
        f"({grouped(n)} forecasts per forecaster and horizon), all from the same start ({data['start']}). "
        "Oracle runs on the true future inputs; onboard is the service's scenario, "
        f"`{data['onboard_scenario']}`. Skill = 1 - MSE / persistence's MSE. Targets: the "
        "bench's checks below."
    )
    return blocks(
        caption, *(pooled_table(data, h) for h in hs), drive_table(data, hs[-1]),
        checks_table(data), training_table(data),
    )  # fmt: skip


def headline(data: Json) -> list[Row]:
    """The onboard forecast's pooled error and skill at each horizon."""
    m = data["overall"][f"{shipped(data)}|{data['onboard_scenario']}"]
    hs = horizons(data)
    checks = [k for c in data["targets"]["drives"].values() for k in c]
    skill = next((k[len(SKILL_CHECK) :] for k in checks if k.startswith(SKILL_CHECK)), None)
    target = "the bench's per-drive checks"
    if skill is not None:
        target = f"skill >= {skill} on the bus drives that warm, and the other per-drive checks"
    return [
        (f"forecast, NARX onboard (`{data['onboard_scenario']}`), {' / '.join(hs)} s ahead, "
         f"{len(data['drives'])} test drives pooled",
         f"mean abs error {' / '.join(num(m[h]['mean_abs_k'], 3) for h in hs)} K, skill "
         f"{' / '.join(num(m[h]['skill'], 2) for h in hs)}", target,
         yes(data["targets"]["all_drives_met"])),
    ]  # fmt: skip
