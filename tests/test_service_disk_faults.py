"""The state directory fills up, then turns read-only, under a running service: on a real
tmpfs of 512 kB mounted in a mount namespace of its own (`unshare -rm`, no root needed
where user namespaces are allowed). The service ticks and publishes throughout, says in
health that it cannot save and why, saves again when it can, and the last good state
file stays intact and loadable at every moment (write, fsync, rename, fsync the dir)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest
from service_helpers import check_payload, cut_log

pytestmark = pytest.mark.slow

SCRIPT = r"""
import json, os, subprocess, sys
from pathlib import Path
from packtherm.service.onboard import state_store
from packtherm.service.onboard.config import load_config
from packtherm.service.onboard.runner import Runner

state_dir, log = Path(sys.argv[1]), sys.argv[2]
state_dir.mkdir(parents=True, exist_ok=True)
subprocess.run(["mount", "-t", "tmpfs", "-o", "size=512k", "tmpfs", str(state_dir)], check=True)
config = load_config(env={}, overrides={"state.dir": str(state_dir), "state.save_every_s": 0.001,
                                        "health.every_s": 1})
path = state_store.state_path(state_dir, config.vehicle_id)
filler = state_dir / "filler"
out = {"payloads": [], "checks": []}

def check(what):
    got = state_store.load(path, config.vehicle_id)
    tmp = sorted(p.name for p in state_dir.iterdir() if p.name.endswith(".tmp"))
    out["checks"].append({"what": what, "reason": got.reason, "tmp": tmp,
                          "tick": got.state["pipeline"]["tick"] if got.state else None,
                          "saves": runner.state.saves})

def fill():
    with open(filler, "wb") as f:
        try:
            while True:
                f.write(b"\0" * 65536)
                f.flush()
        except OSError:
            pass

def mount(*args):
    subprocess.run([*args], check=True)

def read_only():  # a read-only mount over the directory (a remount of the tmpfs itself is
    # refused while the service holds a file open for writing: its lock)
    mount("mount", "--bind", str(state_dir), str(state_dir))
    mount("mount", "-o", "remount,bind,ro", str(state_dir))

FAULTS = {30: ("disk full", fill), 60: ("space again", lambda: filler.unlink()),
          90: ("read-only", read_only), 120: ("writable", lambda: mount("umount", state_dir))}

class Sink:
    def put(self, kind, payload):
        out["payloads"].append([kind, payload])
        return True

def on_tick(result):
    if result.tick in FAULTS:
        what, act = FAULTS[result.tick]
        check(f"before {what}")
        act()

runner = Runner(config, Sink(), log_path=log, speed=0, on_tick=on_tick)
runner.resume()
runner.run()
check("end")
print(json.dumps(out))
"""


def test_a_full_then_read_only_state_directory(tmp_path):
    if shutil.which("unshare") is None:
        pytest.skip("needs util-linux unshare (a mount namespace for a tmpfs of its own)")
    log = cut_log(tmp_path / "l.log", 0.0, 150.0)
    proc = subprocess.run(
        ["unshare", "-rm", sys.executable, "-c", SCRIPT, str(tmp_path / "state"), str(log)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    if proc.returncode != 0 and "Operation not permitted" in proc.stderr[:300]:
        pytest.skip(f"no mount namespace here: {proc.stderr.strip()[:200]}")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.splitlines()[-1])
    payloads = out["payloads"]
    ticks = [p["tick"] for k, p in payloads if k == "estimate"]
    assert ticks == list(range(1, len(ticks) + 1)) and len(ticks) >= 145  # none lost
    health = {p["tick"]: p for k, p in payloads if k == "health"}
    for p in list(health.values())[::20]:
        check_payload("health", p)
    state = {t: h["state"] for t, h in health.items()}
    full, ro = state[50], state[110]
    assert not full["saving"] and full["last_save_error"] == "No space left on device"
    assert not ro["saving"] and ro["last_save_error"] == "Read-only file system"
    assert state[80]["saving"] and state[80]["saves"] > state[50]["saves"]
    assert state[max(state)]["saving"] and state[max(state)]["save_failures"] >= 2 * 25
    checks = {c["what"]: c for c in out["checks"]}
    # the last good state, untouched by the failed saves, and no temporary file left
    for c in out["checks"]:
        assert c["reason"] == "found" and c["tmp"] == [], c
    # (a tick's callback runs before its save: the state on disk is the tick before's)
    assert checks["before space again"]["tick"] == checks["before disk full"]["tick"] == 29
    assert checks["before writable"]["tick"] == checks["before read-only"]["tick"] == 89
    assert checks["end"]["tick"] == ticks[-1]
    stderr = proc.stderr.splitlines()
    assert sum("cannot save the state" in line for line in stderr) == 2  # once per episode
    assert sum("state saved again" in line for line in stderr) == 2
