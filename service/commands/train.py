"""`packtherm train [DRIVE.csv ...] [--manifest FILE] --out MODEL.npz`: fit a NARX model.

Drives: a reference-drive manifest (`--manifest`: its train drives are fitted, its val
drives stop the training and pick the restart; test drives are not read) and/or drive
logs named on the command line (each cut into 70/15/15 % contiguous train/val/test blocks
in time order, `--blocks`), with `--pack` and `--cooling` for those logs.

The network: `--preset` (`heat`: the heat-form NARX that ships; `paper`: the paper's
form, pack current, voltage, speed, acceleration, SOC and pedal with the absolute
temperature fed back, delays 1:2, 7 ReLU units; `temperature`: the temperature form on
per-cell inputs and the temperature relative to ambient), any of whose fields the options
override. Training: Levenberg-Marquardt (`--algorithm lm`, MATLAB trainlm's damping) or
Adam, `--restarts` seeds from `--seed`, optional closed-loop fine-tune
(`--closed-loop-epochs`). A progress bar shows epoch, train and validation MSE and mu.

Writes MODEL.npz (`packtherm.drivers.model_file`) and MODEL.json beside it: the
spec, training metrics, seeds, the training data hash, and the command that rebuilds it.
"""

from __future__ import annotations

import argparse
import json
import shlex
from dataclasses import replace
from pathlib import Path
from typing import Any

from tqdm import tqdm

from packtherm.drivers.model_file import CARD_SCHEMA, save_model
from packtherm.models.forecast.channels import FEATURES, PAPER_INPUTS
from packtherm.models.forecast.dataset import block_splits, of_split
from packtherm.models.forecast.network import FEEDBACKS, FORMS, NarxSpec
from packtherm.service.errors import UserError
from packtherm.service.offline import forecast_inputs as fi

CELL_INPUTS = ("current_cell_a", "current_cell_sq_a2", "power_cell_w", "current_soc_a", "soc")
PRESETS = {
    "heat": dict(form="heat", target="heat_w", inputs=CELL_INPUTS, input_delays=(0, 1),
                 feedback="temp_rel_k", feedback_delays=(1,), hidden=7),
    "temperature": dict(form="temperature", target="increment", inputs=CELL_INPUTS,
                        input_delays=(0, 1), feedback="temp_rel_k", feedback_delays=(1,), hidden=7),
    "paper": dict(form="temperature", target="level", inputs=PAPER_INPUTS, input_delays=(1, 2),
                  feedback="temp_c", feedback_delays=(1, 2), hidden=7),
}  # fmt: skip
DEFAULT_PRESET = "heat"


def configure(p: argparse.ArgumentParser) -> None:
    fi.add_drive_options(p)  # train reads the manifest's train and val drives, never its test
    p.add_argument("--out", required=True, metavar="MODEL.npz", help="model file to write")
    p.add_argument(
        "--preset", default=DEFAULT_PRESET, help=f"{' | '.join(PRESETS)} (default {DEFAULT_PRESET})"
    )
    p.add_argument("--form", help=f"{' | '.join(FORMS)}")
    p.add_argument("--target", help="level | increment (temperature form), heat_w (heat form)")
    p.add_argument("--inputs", help=f"comma-separated features ({', '.join(FEATURES)})")
    p.add_argument("--input-delays", metavar="D,D", help="input delays in s, e.g. 0,1")
    p.add_argument("--feedback", help=f"{' | '.join(FEEDBACKS)}")
    p.add_argument("--feedback-delays", metavar="D,D", help="feedback delays in s, e.g. 1,2")
    p.add_argument("--hidden", type=int, help="hidden ReLU units (preset: 7)")
    p.add_argument("--algorithm", default="lm", choices=("lm", "adam"), help="default lm")
    p.add_argument("--restarts", type=int, default=3, help="random restarts (default 3)")
    p.add_argument("--seed", type=int, default=1, help="seed of the first restart (default 1)")
    p.add_argument("--epochs", type=int, default=100, help="max epochs per restart (default 100)")
    p.add_argument("--closed-loop-epochs", type=int, default=0,
                   help="LM epochs of closed-loop fine-tune over the horizon (default 0: none)")  # fmt: skip
    p.add_argument("--horizon", type=int, default=120, help="forecast horizon, s (default 120)")
    p.add_argument("--row-stride", type=int, default=2, help="fit every n-th sample (default 2)")
    p.add_argument("--blocks", default="0.7,0.15,0.15",
                   help="train,val,test shares of each DRIVE.csv log (default 0.7,0.15,0.15)")  # fmt: skip
    p.add_argument("--threads", type=int, default=1, help="torch threads, 1 or 2 (default 1)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run, needs=("torch",))


def spec_of(args: argparse.Namespace, thermal_mass_j_per_k: float) -> NarxSpec:
    """The preset with the options' overrides."""
    if args.preset not in PRESETS:
        raise UserError(f"--preset {args.preset!r}: must be one of {', '.join(PRESETS)}")
    fields: dict[str, Any] = dict(PRESETS[args.preset])
    for name in ("form", "target", "feedback", "hidden"):
        if getattr(args, name) is not None:
            fields[name] = getattr(args, name)
    if args.form and not args.target:
        fields["target"] = "heat_w" if args.form == "heat" else "level"
    if args.inputs:
        fields["inputs"] = tuple(s.strip() for s in args.inputs.split(","))
    if args.input_delays:
        fields["input_delays"] = fi.int_list("--input-delays", args.input_delays, 0)
    if args.feedback_delays:
        fields["feedback_delays"] = fi.int_list("--feedback-delays", args.feedback_delays, 1)
    if fields["form"] == "heat":
        fields["thermal_mass_j_per_k"] = thermal_mass_j_per_k
    try:
        return NarxSpec(**fields)
    except ValueError as exc:
        raise UserError(f"--preset {args.preset} with the given options: {exc}") from None


def _blocks(text: str) -> tuple[float, float, float]:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) != 3 or min(vals) < 0 or abs(sum(vals) - 1) > 1e-6 or vals[0] <= 0 or vals[1] <= 0:
        raise UserError(f"--blocks {text!r}: need three shares train,val,test summing to 1")
    return vals  # type: ignore[return-value]


def command_line(args: argparse.Namespace) -> str:
    """The canonical command that rebuilds this model (every effective option explicit)."""
    argv = ["packtherm", "train", *args.drives]
    if args.manifest:
        argv += ["--manifest", args.manifest]
    if args.drives:
        argv += ["--pack", args.pack, "--cooling", f"{args.cooling:g}", "--blocks", args.blocks]
    if args.cell:
        argv += ["--cell", args.cell]
    argv += ["--preset", args.preset]
    for opt in (
        "form",
        "target",
        "inputs",
        "input_delays",
        "feedback",
        "feedback_delays",
        "hidden",
    ):
        v = getattr(args, opt)
        if v is not None:
            argv += [f"--{opt.replace('_', '-')}", str(v)]
    argv += ["--algorithm", args.algorithm, "--restarts", str(args.restarts), "--seed",
             str(args.seed), "--epochs", str(args.epochs), "--closed-loop-epochs",
             str(args.closed_loop_epochs), "--horizon", str(args.horizon), "--row-stride",
             str(args.row_stride), "--out", args.out]  # fmt: skip
    return shlex.join(argv)


def run(args: argparse.Namespace) -> int:
    from packtherm.models.forecast.train_lm import LMSettings, TrainSettings, fit

    for opt in ("restarts", "epochs", "horizon", "row_stride", "threads"):
        fi.positive_int(f"--{opt.replace('_', '-')}", getattr(args, opt))
    if args.threads > 2:
        raise UserError(
            f"--threads {args.threads}: at most 2 (the machine's other work needs the rest)"
        )
    if args.closed_loop_epochs < 0:
        raise UserError(f"--closed-loop-epochs {args.closed_loop_epochs}: must be >= 0")
    if not str(args.out).endswith(".npz"):
        raise UserError(f"--out {args.out!r}: the model file must end in .npz")
    cell = fi.cell_of(args)
    spec = spec_of(args, cell.thermal_mass_j_per_k)
    blocks = _blocks(args.blocks)
    listed, logs = fi.read_drives(args, "train", ("train", "val"))
    drives = listed + [b for d in logs for b in block_splits(d, blocks)]
    if not of_split(drives, "train") or not of_split(drives, "val"):
        raise UserError(
            "training needs train and val drives (a manifest with both, or DRIVE.csv logs)"
        )
    settings = TrainSettings(
        algorithm=args.algorithm,
        restarts=args.restarts,
        seed=args.seed,
        row_stride=args.row_stride,
        lm=replace(LMSettings(), max_epochs=args.epochs),
        adam_epochs=args.epochs,
        horizon_s=args.horizon,
        closed_loop_epochs=args.closed_loop_epochs,
    )
    bar = tqdm(desc="train", unit=" epoch", disable=args.quiet, leave=False)
    stage = [""]

    def progress(tag: str, rec) -> None:
        if tag != stage[0]:
            stage[0] = tag
            bar.set_description(tag)
        val = "-" if rec.val_mse is None else f"{rec.val_mse:.3g}"
        bar.set_postfix_str(
            f"epoch {rec.epoch} train {rec.train_mse:.3g} val {val} mu {rec.mu:.0e}"
        )
        bar.update(1)

    try:
        result = fit(spec, drives, settings, progress, threads=args.threads)
    finally:
        bar.close()
    model = result.model
    model.metadata["command"] = command_line(args)
    model.metadata["cell"] = args.cell or fi.DEFAULT_CELL
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_model(model, out)
    card = {"schema": CARD_SCHEMA, "model": model.name, "file": out.name,
            "spec": spec.to_dict(), **model.metadata}  # fmt: skip
    out.with_suffix(".json").write_text(json.dumps(card, indent=1) + "\n")
    tr = model.metadata["training"]
    print(
        f"{out}: {model.name}, {tr['train_rows']} training rows, val closed-loop MSE "
        f"{tr['val_closed_loop_mse_k2']:.2e} K^2 over {args.horizon} s, {result.seconds:.1f} s"
    )
    return 0
