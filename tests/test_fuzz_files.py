"""Hostile config, cell and model files handed to `packtherm run` and `packtherm cell`:
truncated, wrong types, huge, NaN and infinity, nested too deeply, aliases that expand to a
billion nodes, YAML tags and pickles crafted to run code, zip bombs and array headers that
lie. Each is one line naming the file (exit 78 for the service, 2 for `cell`), within a few
seconds, and nothing it asks for is run (a canary file it would create stays absent).

The cases run in one child process (each under an alarm, so a hang is reported, not
waited for); the bundled files are the seeds."""

from __future__ import annotations

import io
import json
import pickle
import random
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from service_helpers import cut_log

from packtherm.deploy import bundled

RUNNER = r"""
import contextlib, io, json, signal, sys, time
from packtherm.service.cli import main
def hang(*_):
    raise TimeoutError("no answer in 20 s")
signal.signal(signal.SIGALRM, hang)
for line in sys.stdin:
    name, argv = json.loads(line)
    err = io.StringIO()
    t0 = time.monotonic()
    signal.alarm(20)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = main(argv)
    except BaseException as exc:  # what escaped: the test fails on it
        rc = f"{type(exc).__name__}: {exc}"[:300]
    finally:
        signal.alarm(0)
    print(json.dumps({"name": name, "rc": rc, "err": err.getvalue()[-2000:],
                      "s": round(time.monotonic() - t0, 2)}), flush=True)
"""
ALIASES = "".join(
    f"  {c}: &{c} [" + (",".join(["*" + p] * 9) if p else ",".join(["1.0"] * 9)) + "]\n"
    for p, c in zip(["", *"abcdefgh"], "abcdefghi", strict=True)
)  # i expands to 9**9 numbers


class PickleBomb:
    def __init__(self, canary: Path) -> None:
        self.canary = canary

    def __reduce__(self):
        return (Path.touch, (self.canary,))


def _npz(arrays: dict, compressed: bool = True) -> bytes:
    buf = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buf, **arrays)
    return buf.getvalue()


def cases(w: Path, canary: Path) -> dict[str, tuple[str, bytes | str]]:
    """name -> (kind, content); kind: config, cell, model."""
    cfg = bundled("config/default.yaml").read_text()
    cfg = cfg.replace("../can/packtherm.dbc", str(bundled("can/packtherm.dbc")))
    cell = bundled("cells/lfp-20ah.yaml").read_text()
    rng = random.Random(28)
    tag = f'!!python/object/apply:pathlib.Path.touch ["{canary}"]'
    out: dict[str, tuple[str, bytes | str]] = {}
    for k in range(2):
        out[f"config truncated {k}"] = ("config", cfg[: rng.randrange(40, len(cfg) // 3)])
        out[f"cell truncated {k}"] = ("cell", cell[: rng.randrange(len(cell))])
    out["config with a python tag"] = ("config", cfg.replace("bus-001", tag, 1))
    out["config with a python name"] = ("config", cfg + "\nx: !!python/name:os.system\n")
    out["cell with a python tag"] = ("cell", cell.replace("\ngrid:", f"\nnotes: {tag}\ngrid:", 1))
    for key, bad in (("limit_c: 35.0", "limit_c: .nan"), ("cooling_w_per_k: 0.0", "cooling_w_per_k: .inf"),
                     ("stale_after_s: 2.0", "stale_after_s: .nan"), ("horizon_s: 120", "horizon_s: 1e300"),
                     ("save_every_s: 10.0", "save_every_s: -1"), ("channel: vcan0", "channel: {a: 1}"),
                     ("connect: []", "connect: [5]"), ("bus-001", "[bus-001]"), ("state:\n", "state: [1]\nx:\n"),
                     ("estimator: {}", "estimator: {sensor_step_k: [1, 2]}"),
                     ("inputs: {}", "inputs: {ambient_c: hot}")):  # fmt: skip
        out[f"config {bad}"] = ("config", cfg.replace(key, bad, 1))
    out["config of a million scenarios"] = (
        "config", cfg.replace("[heat-average, recent]", "[" + "recent, " * 200_000 + "recent]"),
    )  # fmt: skip
    out["config nested 3000 deep"] = ("config", cfg + "\nx: " + "[" * 3000 + "]" * 3000)
    out["config of a billion aliases"] = (
        "config",
        cfg.replace("estimator: {}", "estimator:\n" + ALIASES.replace("  a:", "  sensor_step_k:")),
    )
    out["config not text"] = ("config", bytes(range(256)) * 64)
    out["config in UTF-16"] = ("config", cfg.encode("utf-16"))
    out["config empty"] = ("config", "")
    out["config a list"] = ("config", "[1, 2, 3]\n")
    out["cell of a billion aliases"] = (
        "cell", cell.replace("\ngrid:", "\nprovenance:\n" + ALIASES + "grid:", 1).replace("  r0_ohm: ", "  r0_ohm: *i\n  x: ", 1),
    )  # fmt: skip
    out["cell nested 3000 deep"] = (
        "cell",
        cell.replace("\ngrid:", "\nnotes: " + "[" * 3000 + "]" * 3000 + "\ngrid:", 1),
    )
    out["cell of 2 million numbers"] = (
        "cell",
        cell.replace("grid:\n", "grid:\n  soc: [" + "0.5, " * 2_000_000 + "1]\n", 1),
    )
    out["cell capacity NaN"] = (
        "cell",
        re.sub(r"capacity_ah: \S+", "capacity_ah: .nan", cell, count=1),
    )
    out["cell capacity text"] = (
        "cell",
        re.sub(r"capacity_ah: \S+", "capacity_ah: lots", cell, count=1),
    )
    out["cell mass negative"] = ("cell", re.sub(r"mass_kg: \S+", "mass_kg: -1.0", cell, count=1))
    out["cell table with NaN"] = ("cell", re.sub(r"(  r0_ohm: \[+)", r"\1.nan, ", cell, count=1))
    good = bundled("models/narx-city-bus.npz").read_bytes()
    with np.load(bundled("models/narx-city-bus.npz")) as z:
        arrays = {k: z[k] for k in z.files}
    out["model truncated"] = ("model", good[: len(good) // 2])
    out["model not a zip"] = ("model", bytes(range(256)) * 16)
    out["model a pickle"] = ("model", pickle.dumps(PickleBomb(canary)))
    out["model an object array"] = (
        "model",
        _npz({**arrays, "w1": np.array([PickleBomb(canary)], dtype=object)}, False),
    )
    out["model a NaN weight"] = (
        "model",
        _npz({**arrays, "w1": np.full_like(arrays["w1"], np.nan)}),
    )
    out["model a wrong shape"] = ("model", _npz({**arrays, "w1": np.zeros((3, 3, 3))}))
    out["model complex weights"] = ("model", _npz({**arrays, "w1": arrays["w1"].astype(complex)}))
    out["model a zip bomb"] = ("model", _npz({**arrays, "pad": np.zeros(40_000_000, np.uint8)}))
    out["model meta nested deep"] = ("model", _npz({**arrays, "meta": np.array("[" * 100_000)}))
    out["model meta not JSON"] = ("model", _npz({**arrays, "meta": np.array("{" * 1000)}))
    lie = io.BytesIO()
    with zipfile.ZipFile(lie, "w") as zf:
        for k, v in arrays.items():
            one = io.BytesIO()
            np.save(one, v)
            zf.writestr(f"{k}.npy", one.getvalue())
        head = io.BytesIO()
        np.lib.format.write_array_header_1_0(
            head, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)}
        )
        zf.writestr("huge.npy", head.getvalue() + bytes(64))
    out["model a header that lies"] = ("model", lie.getvalue())
    return out


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    w = tmp_path_factory.mktemp("hostile")
    canary = w / "canary"
    log = cut_log(w / "short.log", 0.0, 5.0)
    cfg = bundled("config/default.yaml").read_text()
    cfg = cfg.replace("../can/packtherm.dbc", str(bundled("can/packtherm.dbc")))
    run = ["run", "--log", str(log), "--speed", "0", "--no-state", "--listen", "tcp/127.0.0.1:0"]
    lines, files = [], {}
    for n, (name, (kind, content)) in enumerate(cases(w, canary).items()):
        path = w / f"case-{n}.{'npz' if kind == 'model' else 'yaml'}"
        (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)  # type: ignore[operator]
        if kind == "cell":
            argv = ["cell", str(path)]
        elif kind == "model":
            wrapper = w / f"case-{n}-config.yaml"
            wrapper.write_text(cfg + f"\nmodel: {path}\n")
            argv = [*run, "--config", str(wrapper)]
        else:
            argv = [*run, "--config", str(path)]
        files[name] = (kind, path)
        lines.append(json.dumps([name, argv]))
    proc = subprocess.run([sys.executable, "-c", RUNNER], input="\n".join(lines) + "\n",
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    got = {r["name"]: r for r in map(json.loads, proc.stdout.splitlines())}
    assert set(got) == set(files)
    return got, files, canary


def test_every_hostile_file_is_one_line_naming_it_and_nothing_runs(outcomes):
    got, files, canary = outcomes
    for name, r in got.items():
        kind, path = files[name]
        if "truncated" in name and r["rc"] == 0:
            continue  # cut where what is left is still a valid file (every key has a default)
        assert r["rc"] == (2 if kind == "cell" else 78), (name, r)
        lines = r["err"].splitlines()
        assert len(lines) == 1 and "Traceback" not in r["err"], (name, r["err"][:500])
        assert str(path) in lines[0] and len(lines[0]) < 600, (name, lines[0][:300])
    assert not canary.exists()


def test_the_reasons_say_what_was_wrong(outcomes):
    got, _, _ = outcomes
    said = {name: r["err"] for name, r in got.items()}
    expect = {
        "config with a python tag": "not valid YAML",
        "config nested 3000 deep": "nested too deeply",
        "config of a billion aliases": "expands to more than 1,000,000 YAML nodes",
        "config of a million scenarios": "larger than 1 MiB",
        "cell of 2 million numbers": "larger than 1 MiB",
        "cell of a billion aliases": "expands to more than 1,000,000 YAML nodes",
        "model a pickle": "not a readable .npz model file",
        "model an object array": "Object arrays cannot be loaded",
        "model a zip bomb": "more than 16,777,216",
        "model a header that lies": "its header claims 8,000,000,000,000 bytes",
        "model meta nested deep": "nested too deeply",
        "model a NaN weight": "contains NaN or infinity",
        "config limit_c: .nan": "precool.limit_c: must be a finite number, got nan",
    }
    for name, needle in expect.items():
        assert needle in said[name], (name, said[name])


def test_no_hostile_file_takes_long(outcomes):
    got, _, _ = outcomes
    slow = {name: r["s"] for name, r in got.items() if r["s"] > 15.0}
    assert not slow, slow  # (bounded by the child's 20-s alarm: a hang fails above)
