"""Real kernel SocketCAN in a QEMU VM (tools/vcan-vm): can-utils and python-can on vcan0.

Python start-up in the guest is 20-30x slower than on the host, so the CAN checks share
one boot and one guest process: (a) cansend -> candump, (b) canplayer replays a candump
log written here with python-can, and a python-can `socketcan` reader receives it.
"""

from __future__ import annotations

import inspect
import json
import sys
from pathlib import Path
from types import ModuleType

import can
import pytest
from vcan_vm import REPO_ROOT, vcan_vm

pytestmark = pytest.mark.vm

__all__ = ["vcan_vm"]  # the fixture, re-exported so pytest finds it here

VM_TIMEOUT_S = 300.0  # generous: the machine is shared; a normal run takes ~15 s
GUEST_TIMEOUT_S = 30.0
CANSEND_FRAMES = ["123#DEADBEEF", "1ABCDEF0#0102030405060708", "7FF#"]


def guest_check(log_path: str, cansend_frames: list[str], timeout_s: float) -> None:
    """Runs inside the VM (its source goes to `python -c`); prints one JSON line."""
    import json
    import subprocess
    import time
    from pathlib import Path

    def wait_for_receivers(count: int) -> None:
        """Until `count` sockets listen on vcan0, so nothing is sent before they bind."""
        rcvlist = Path("/proc/net/can/rcvlist_all")
        deadline = time.monotonic() + timeout_s
        while sum(" vcan0 " in line for line in rcvlist.read_text().splitlines()) < count:
            if time.monotonic() > deadline:
                raise TimeoutError(f"fewer than {count} CAN receivers on vcan0")
            time.sleep(0.01)

    n = str(len(cansend_frames))
    candump = subprocess.Popen(["candump", "-L", "-n", n, "vcan0"], stdout=subprocess.PIPE)
    wait_for_receivers(1)
    for frame in cansend_frames:
        subprocess.run(["cansend", "vcan0", frame], check=True)
    dumped, _ = candump.communicate(timeout=timeout_s)

    import can  # only now: the import takes seconds under emulation

    received = []
    with can.Bus(interface="socketcan", channel="vcan0") as bus:
        player = subprocess.run(["canplayer", "-I", log_path], timeout=timeout_s, check=False)
        while (msg := bus.recv(timeout=0.5)) is not None:
            received.append(
                [msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame, msg.data.hex()]
            )
    result = {
        "candump": dumped.decode().splitlines(),
        "candump_rc": candump.returncode,
        "canplayer_rc": player.returncode,
        "received": received,
    }
    print(json.dumps(result))


def log_messages() -> list[can.Message]:
    """16 frames: standard and 29-bit IDs, DLC 0..8, 2 ms apart."""
    messages = []
    for i in range(16):
        extended = i % 3 == 2
        messages.append(
            can.Message(
                timestamp=1000.0 + 0.002 * i,
                arbitration_id=0x18FF0000 + 0x111 * i if extended else 0x7FF - 0x45 * i,
                is_extended_id=extended,
                data=bytes((37 * i + k) % 256 for k in range(i % 9)),
                channel="vcan0",
            )
        )
    return messages


def frame_key(msg: can.Message) -> list:
    return [msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame, msg.data.hex()]


@pytest.fixture(scope="module")
def can_run(vcan_vm: ModuleType, tmp_path_factory: pytest.TempPathFactory) -> tuple:
    """One VM boot running guest_check; gives (VmResult, its JSON, frames in the log)."""
    log_path = tmp_path_factory.mktemp("vcan") / "replay.log"
    with can.CanutilsLogWriter(log_path, channel="vcan0") as writer:
        for msg in log_messages():
            writer.on_message_received(msg)
    expected = [frame_key(m) for m in can.LogReader(log_path)]
    assert expected == [frame_key(m) for m in log_messages()]  # the log says what we wrote

    code = f"{inspect.getsource(guest_check)}\n"
    code += f"guest_check({str(log_path)!r}, {CANSEND_FRAMES!r}, {GUEST_TIMEOUT_S!r})\n"
    result = vcan_vm.run_in_vm([sys.executable, "-c", code], str(REPO_ROOT), VM_TIMEOUT_S)
    assert result.returncode == 0, result.stderr
    return result, json.loads(result.stdout.splitlines()[-1]), expected


def test_cansend_reaches_candump(can_run: tuple) -> None:
    _, out, _ = can_run
    assert out["candump_rc"] == 0
    # candump -L lines: "(timestamp) vcan0 ID#DATA"
    seen = [line.split()[1:] for line in out["candump"]]
    assert seen == [["vcan0", frame] for frame in CANSEND_FRAMES]


def test_canplayer_replay_reaches_python_can_socketcan(can_run: tuple) -> None:
    _, out, expected = can_run
    assert out["canplayer_rc"] == 0
    assert out["received"] == expected


def test_command_status_cwd_env_output_and_isolation(
    vcan_vm: ModuleType, tmp_path_factory: pytest.TempPathFactory
) -> None:
    shared = tmp_path_factory.mktemp("shared")
    private = tmp_path_factory.mktemp("private")
    script = (
        'printf "%s|%s|%s|%s\\n" "$PWD" "$PACKTHERM_X" "$1" "$(uname -r)"; '
        'echo to-stderr >&2; touch "$2/written" "$3/written"; exit 7'
    )
    arg = "an 'argument' with $spaces"
    result = vcan_vm.run_in_vm(
        ["sh", "-c", script, "sh", arg, str(shared), str(private)],
        cwd=str(REPO_ROOT / "deploy"),
        timeout_s=VM_TIMEOUT_S,
        env={"PACKTHERM_X": "a b'c $HOME"},
        writable_dir=str(shared),
    )
    assert result.returncode == 7
    fields = result.stdout.rstrip("\n").split("|")
    assert fields == [str(REPO_ROOT / "deploy"), "a b'c $HOME", arg, vcan_vm.find_kernel()]
    assert result.stderr == "to-stderr\n"
    assert (shared / "written").exists()  # the writable share reaches the host
    assert not (private / "written").exists()  # the rest of the host is read-only
    assert list(shared.iterdir()) == [shared / "written"]  # control files cleaned up
    assert "command exited with status 7" in Path(result.console_log_path).read_text()


def test_timeout_kills_qemu(vcan_vm: ModuleType) -> None:
    with pytest.raises(vcan_vm.VmTimeoutError) as caught:
        vcan_vm.run_in_vm(["sleep", "600"], cwd="/", timeout_s=2.0)
    console = str(caught.value.console_log_path).encode()
    alive = [p for p in Path("/proc").glob("[0-9]*/cmdline") if _holds(p, console)]
    assert alive == []


def _holds(cmdline: Path, needle: bytes) -> bool:
    try:
        return needle in cmdline.read_bytes()
    except OSError:  # the process ended while we looked
        return False


def test_vcan_setup_script_creates_vcan_once_and_refuses_bitrate_on_vcan(
    vcan_vm: ModuleType,
) -> None:
    script = (
        "s=deploy/vcan-setup.sh; n=/sys/class/net/vcan1; "
        'bash $s vcan vcan1 && i=$(cat $n/ifindex) && bash $s vcan vcan1 && echo "$i $(cat $n/ifindex) $(cat $n/flags)"; '
        'bash $s can vcan0 500000; echo "can-status $?"'
    )
    result = vcan_vm.run_in_vm(["sh", "-c", script], str(REPO_ROOT), VM_TIMEOUT_S)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[:2] == ["vcan1: vcan up"] * 2
    first_index, second_index, flags = lines[2].split()
    assert first_index == second_index  # the second run did not recreate the link
    assert int(flags, 16) & 0x1  # IFF_UP
    assert lines[3] == "can-status 2"
    assert "virtual CAN interface" in result.stderr
