#!/usr/bin/env python3
"""Run one command inside a tiny QEMU VM whose Debian kernel has a real SocketCAN stack.

Why: the host kernel has no CAN support and /dev/kvm here is PVM, which cannot boot a
stock kernel, so the real kernel CAN path (vcan0, can-utils, python-can `socketcan`) is
tested in a guest under QEMU software emulation (TCG). The guest sees the host `/`
read-only over 9p with a tmpfs overlay on top, chroots into it, creates and brings up
`vcan0`, runs the command with the given working directory and environment, and powers
off. Same paths as on the host, so a project venv runs unchanged inside it.

Out of the guest: stdout and stderr on serial ports ttyS1/ttyS2 (QEMU `-chardev file`),
the exit status on a writable 9p share, the kernel console (ttyS0) in a log file.

Standard library only: importable (`run_in_vm`, `unavailable_reason`) and a CLI
(`vcanvm.py --help`). See README.md next to this file.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import lzma
import os
import re
import shlex
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

QEMU = "qemu-system-x86_64"
BUSYBOX = Path("/bin/busybox")
# What install-deps.sh installs (the same list): QEMU, a kernel with vcan, static busybox
# for the initramfs, can-utils for the commands the tests run in the guest.
DEBIAN_PACKAGES = ("qemu-system-x86", "linux-image-amd64", "busybox-static", "can-utils")
CAN_UTILS = ("candump", "cansend", "canplayer")
MODULES = ("virtio_pci", "9pnet_virtio", "9p", "overlay", "can", "can_raw", "can_bcm", "vcan")
CACHE_ENV = "PACKTHERM_VCAN_VM_CACHE"
DEFAULT_PATH = "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin"
DEFAULT_ENV = {"PATH": DEFAULT_PATH, "HOME": "/root", "LANG": "C.UTF-8"}
KEEP_CONSOLE_LOGS = 20
# 9p message size: bigger messages mean fewer round trips through the emulated virtqueue.
NINEP_OPTS = "trans=virtio,version=9p2000.L,msize=262144"

# /init of the initramfs (busybox sh). Parameters arrive as kernel command-line words
# `vcanvm_share=...` / `vcanvm_ctl=...`, which the kernel passes to init as environment.
INIT_SCRIPT = r"""#!/bin/busybox sh
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev
log() { echo "vcanvm: $* (uptime $(cut -d' ' -f1 /proc/uptime) s)" > /dev/console; }
die() { log "FAILED: $*"; poweroff -f; sleep 5; reboot -f; }
log "init started"
while read -r ko; do insmod "/lib/modules/$ko" || die "insmod $ko"; done < /modules.list
mkdir -p /host /rw /newroot
mount -t 9p -o "ro,@NINEP@" hostroot /host || die "mount host root over 9p"
mount -t tmpfs -o mode=0755 tmpfs /rw
mkdir -p /rw/upper /rw/work
mount -t overlay overlay -o lowerdir=/host,upperdir=/rw/upper,workdir=/rw/work /newroot \
    || die "mount overlay"
mount -t proc proc /newroot/proc
mount -t sysfs sysfs /newroot/sys
mount -t devtmpfs devtmpfs /newroot/dev
mkdir -p /newroot/dev/pts /newroot/dev/shm
mount -t devpts devpts /newroot/dev/pts
mount -t tmpfs -o mode=1777 tmpfs /newroot/dev/shm
mkdir -p "/newroot$vcanvm_share"
mount -t 9p -o "@NINEP@" share "/newroot$vcanvm_share" || die "mount writable share"
ip link set lo up
ip link add dev vcan0 type vcan || die "create vcan0"
ip link set vcan0 up || die "bring up vcan0"
exec 3>/dev/ttyS1 4>/dev/ttyS2
stty -F /dev/ttyS1 raw -echo && stty -F /dev/ttyS2 raw -echo || die "stty serial ports"
ctl="/newroot$vcanvm_ctl"
cut -d' ' -f1 /proc/uptime > "$ctl/start"
log "command started"
chroot /newroot /bin/sh "$vcanvm_ctl/job.sh" </dev/null >&3 2>&4
rc=$?
cut -d' ' -f1 /proc/uptime > "$ctl/end"
echo "$rc" > "$ctl/rc"
exec 3>&- 4>&-
sync
log "command exited with status $rc"
poweroff -f
""".replace("@NINEP@", NINEP_OPTS)


class VmError(RuntimeError):
    """The VM could not run the command (not the command failing)."""


class VmTimeoutError(VmError):
    """The VM did not finish within the timeout; QEMU was killed."""

    def __init__(self, message: str, stdout: str, stderr: str, console_log_path: Path):
        super().__init__(message)
        self.stdout = stdout
        self.stderr = stderr
        self.console_log_path = console_log_path


@dataclass(frozen=True)
class VmResult:
    """Outcome of one command run in the VM; times in seconds of host wall clock."""

    returncode: int
    stdout_bytes: bytes
    stderr_bytes: bytes
    console_log_path: Path
    wall_s: float
    command_s: float

    @property
    def stdout(self) -> str:
        return self.stdout_bytes.decode(errors="replace")

    @property
    def stderr(self) -> str:
        return self.stderr_bytes.decode(errors="replace")

    @property
    def overhead_s(self) -> float:
        """Wall time not spent in the command: QEMU start, boot, vcan0 set-up, power-off."""
        return self.wall_s - self.command_s


def cache_dir() -> Path:
    """Where the extracted kernel and the initramfs are kept ($PACKTHERM_VCAN_VM_CACHE)."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "packtherm" / "vcan-vm"


def _version_key(version: str) -> list[tuple[int, str]]:
    return [
        (int(part), "") if part.isdigit() else (-1, part) for part in re.split(r"(\d+)", version)
    ]


def _vcan_module(version: str) -> Path | None:
    found = sorted(Path("/lib/modules", version).glob("kernel/drivers/net/can/vcan.ko*"))
    return found[0] if found else None


def find_kernel() -> str | None:
    """Newest kernel version with both /boot/vmlinuz-<ver> and a vcan module, else None."""
    versions = [p.name.removeprefix("vmlinuz-") for p in Path("/boot").glob("vmlinuz-*")]
    usable = [v for v in versions if _vcan_module(v) is not None]
    return max(usable, key=_version_key) if usable else None


def _is_static_elf(path: Path) -> bool:
    """True for an ELF executable without a PT_INTERP segment (needs no dynamic loader)."""
    data = path.read_bytes()
    if data[:4] != b"\x7fELF" or data[4] != 2:
        return False
    (phoff,) = struct.unpack_from("<Q", data, 0x20)
    phentsize, phnum = struct.unpack_from("<HH", data, 0x36)
    types = (struct.unpack_from("<I", data, phoff + i * phentsize)[0] for i in range(phnum))
    return 3 not in types  # PT_INTERP


def unavailable_reason() -> str | None:
    """None when the VM can run here; otherwise one line saying what is missing."""
    if shutil.which(QEMU) is None:
        return f"{QEMU} is not installed (apt-get install --no-install-recommends qemu-system-x86)"
    if find_kernel() is None:
        return "no /boot/vmlinuz-* with a vcan module (apt-get install linux-image-amd64)"
    if not BUSYBOX.is_file() or not _is_static_elf(BUSYBOX):
        return f"{BUSYBOX} is not a static busybox (apt-get install busybox-static)"
    missing = [tool for tool in CAN_UTILS if shutil.which(tool) is None]
    if missing:
        return f"{', '.join(missing)} not installed (apt-get install can-utils)"
    return None


def extract_vmlinux(bzimage: bytes) -> bytes:
    """The uncompressed ELF kernel inside a bzImage whose payload is xz-compressed.

    QEMU boots an ELF vmlinux through PVH, skipping the kernel's self-decompression,
    which takes long under software emulation.
    """
    if bzimage[0x202:0x206] != b"HdrS":
        raise VmError("not a bzImage: no 'HdrS' boot-protocol signature")
    setup_sects = bzimage[0x1F1] or 4
    payload_offset, payload_length = struct.unpack_from("<II", bzimage, 0x248)
    start = (setup_sects + 1) * 512 + payload_offset
    payload = bzimage[start : start + payload_length]
    if not payload.startswith(b"\xfd7zXZ\x00"):
        raise VmError(f"kernel payload is not xz (starts with {payload[:6].hex()})")
    elf = lzma.LZMADecompressor(format=lzma.FORMAT_XZ).decompress(payload)
    if elf[:4] != b"\x7fELF":
        raise VmError("decompressed kernel payload is not an ELF file")
    return elf


def module_load_order(version: str) -> list[Path]:
    """Module files for MODULES and their dependencies, in insmod order, without repeats."""
    order: list[Path] = []
    for name in MODULES:
        out = subprocess.run(
            ["modprobe", "-S", version, "--show-depends", name],
            capture_output=True,
            text=True,
            check=False,
        )
        if out.returncode != 0:
            raise VmError(f"modprobe --show-depends {name} failed: {out.stderr.strip()}")
        for line in out.stdout.splitlines():
            words = line.split()
            if words[:1] == ["insmod"] and Path(words[1]) not in order:
                order.append(Path(words[1]))
            # "builtin <name>" lines need nothing loaded.
    return order


def _read_module(path: Path) -> bytes:
    if path.suffix == ".xz":
        return lzma.decompress(path.read_bytes())
    if path.suffix == ".ko":
        return path.read_bytes()
    raise VmError(f"cannot decompress kernel module {path} (only .ko and .ko.xz are supported)")


def _cpio_newc(entries: list[tuple[str, int, bytes, int]]) -> bytes:
    """An initramfs archive in the kernel's "newc" cpio format.

    Entries are (name, mode, data, rdev); rdev is a (major << 8 | minor) device number for
    device nodes. Written here because the standard library has no cpio writer.
    """
    out = io.BytesIO()

    def pad4() -> None:
        out.write(b"\0" * (-out.tell() % 4))

    for ino, (name, mode, data, rdev) in enumerate([*entries, ("TRAILER!!!", 0, b"", 0)], 1):
        encoded = name.encode() + b"\0"
        fields = (ino, mode, 0, 0, 1, 0, len(data), 0, 0, rdev >> 8, rdev & 0xFF, len(encoded), 0)
        out.write(b"070701" + b"".join(b"%08X" % f for f in fields))
        out.write(encoded)
        pad4()
        out.write(data)
        pad4()
    return out.getvalue()


def build_initramfs(version: str) -> bytes:
    """Static busybox, the CAN/9p/overlay modules and /init, as an uncompressed cpio."""
    modules = module_load_order(version)
    entries: list[tuple[str, int, bytes, int]] = [
        (d, 0o040755, b"", 0)
        for d in ("bin", "dev", "proc", "sys", "lib", "lib/modules", "host", "rw", "newroot")
    ]
    entries.append(("dev/console", 0o020600, b"", 5 << 8 | 1))
    entries.append(("bin/busybox", 0o100755, BUSYBOX.read_bytes(), 0))
    entries.append(("init", 0o100755, INIT_SCRIPT.encode(), 0))
    names = []
    for path in modules:
        name = path.name.removesuffix(".xz")
        names.append(name)
        entries.append((f"lib/modules/{name}", 0o100644, _read_module(path), 0))
    entries.append(("modules.list", 0o100644, "".join(f"{n}\n" for n in names).encode(), 0))
    return _cpio_newc(entries)


def _write_atomically(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".")
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.replace(tmp, path)


def prepare(version: str | None = None) -> tuple[Path, Path]:
    """Paths of the cached vmlinux and initramfs for `version`, building them if needed."""
    version = version or find_kernel()
    if version is None:
        raise VmError("no /boot/vmlinuz-* with a vcan module")
    vmlinuz = Path("/boot", f"vmlinuz-{version}")
    st = vmlinuz.stat()
    kernel_dir = cache_dir() / version
    vmlinux = kernel_dir / f"vmlinux-{st.st_size}-{int(st.st_mtime)}"
    if not vmlinux.exists():
        _write_atomically(vmlinux, extract_vmlinux(vmlinuz.read_bytes()))
    key = hashlib.sha256(INIT_SCRIPT.encode() + BUSYBOX.read_bytes())
    key.update(f"{' '.join(MODULES)} {vmlinux.name}".encode())  # new kernel build: rebuild
    initramfs = kernel_dir / f"initramfs-{key.hexdigest()[:16]}.cpio"
    if not initramfs.exists():
        _write_atomically(initramfs, build_initramfs(version))
    return vmlinux, initramfs


def _job_script(argv: list[str], cwd: str, env: dict[str, str]) -> str:
    assignments = " ".join(shlex.quote(f"{k}={v}") for k, v in env.items())
    return (
        f"cd {shlex.quote(cwd)} || exit 125\n"
        f"exec /usr/bin/env -i {assignments} {shlex.join(argv)}\n"
    )


def _console_log_path(log_dir: Path) -> Path:
    log_dir.mkdir(parents=True, exist_ok=True)
    old = sorted(log_dir.glob("console-*.log"), key=lambda p: p.stat().st_mtime)
    for stale in old[: max(0, len(old) - KEEP_CONSOLE_LOGS + 1)]:
        stale.unlink(missing_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return log_dir / f"console-{stamp}-{os.getpid()}-{time.monotonic_ns() % 10**6}.log"


def _check_guest_path(kind: str, path: str) -> None:
    """Paths travel on the kernel command line: absolute, no whitespace or quotes."""
    if not path.startswith("/") or re.search(r"[\s\"']", path):
        raise VmError(f"{kind} must be an absolute path without whitespace or quotes: {path!r}")


def _opt(path: Path) -> str:
    """A path as a QEMU option value (a comma is written twice)."""
    return str(path).replace(",", ",,")


def qemu_command(
    vmlinux: Path, initramfs: Path, share: Path, ctl: Path, run_dir: Path, console: Path
) -> list[str]:
    """The QEMU command line: TCG, PVH boot of vmlinux, two 9p shares, three serial files."""
    append = f"console=ttyS0 panic=-1 rdinit=/init vcanvm_share={share} vcanvm_ctl={ctl}"
    cmd = [QEMU, "-accel", "tcg,thread=multi", "-cpu", "max", "-machine", "pc"]
    cmd += ["-smp", "1", "-m", "1G", "-nodefaults", "-no-reboot", "-display", "none"]
    cmd += ["-kernel", str(vmlinux), "-initrd", str(initramfs), "-append", append]
    for tag, path in (("con", console), ("out", run_dir / "stdout"), ("err", run_dir / "stderr")):
        cmd += ["-chardev", f"file,id={tag},path={_opt(path)}", "-serial", f"chardev:{tag}"]
    for tag, path, ro in (("hostroot", Path("/"), ",readonly=on"), ("share", share, "")):
        cmd += [
            "-fsdev",
            f"local,id={tag},path={_opt(path)},security_model=none,multidevs=remap{ro}",
        ]
        cmd += ["-device", f"virtio-9p-pci,fsdev={tag},mount_tag={tag}"]
    return cmd


def run_in_vm(
    argv: list[str],
    cwd: str,
    timeout_s: float,
    env: dict[str, str] | None = None,
    writable_dir: str | None = None,
    log_dir: str | None = None,
) -> VmResult:
    """Run `argv` in `cwd` inside the VM, with vcan0 up, and return its outcome.

    The guest sees the host file system read-only at the same paths; writes land in a
    tmpfs overlay and are lost, except under `writable_dir` (a host directory shared
    writable at the same path; a fresh temporary one when None; it also holds a hidden
    `.vcanvm-ctl-*` directory for the run, removed afterwards). The environment is
    PATH, HOME=/root and LANG=C.UTF-8, updated with `env`. Raises VmTimeoutError (QEMU
    killed) after `timeout_s` seconds, VmError when the guest never ran the command.
    """
    if not argv:
        raise VmError("argv is empty")
    reason = unavailable_reason()
    if reason:
        raise VmError(reason)
    _check_guest_path("cwd", cwd)
    if not Path(cwd).is_dir():
        raise VmError(f"cwd {cwd!r} is not a directory (the guest sees the host's)")
    if writable_dir is not None and not Path(writable_dir).is_dir():
        raise VmError(f"writable_dir {writable_dir!r} is not a directory")
    vmlinux, initramfs = prepare()
    console = _console_log_path(Path(log_dir) if log_dir else cache_dir() / "logs")
    with tempfile.TemporaryDirectory(prefix="vcanvm-") as tmp:
        run_dir = Path(tmp)
        share = Path(writable_dir).resolve() if writable_dir else run_dir / "share"
        share.mkdir(exist_ok=True)
        _check_guest_path("writable_dir", str(share))
        ctl = Path(tempfile.mkdtemp(prefix=".vcanvm-ctl-", dir=share))
        try:
            (ctl / "job.sh").write_text(_job_script(argv, cwd, {**DEFAULT_ENV, **(env or {})}))
            cmd = qemu_command(vmlinux, initramfs, share, ctl, run_dir, console)
            return _boot(cmd, timeout_s, run_dir, ctl, console)
        finally:
            shutil.rmtree(ctl, ignore_errors=True)


def _read_bytes(path: Path) -> bytes:
    return path.read_bytes() if path.exists() else b""


def _read_text(path: Path) -> str:
    return _read_bytes(path).decode(errors="replace")


def _boot(cmd: list[str], timeout_s: float, run_dir: Path, ctl: Path, console: Path) -> VmResult:
    start = time.monotonic()
    proc = subprocess.Popen(
        cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT
    )
    try:
        qemu_output, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise VmTimeoutError(
            f"VM did not finish within {timeout_s:g} s; QEMU killed (console log: {console})",
            _read_text(run_dir / "stdout"),
            _read_text(run_dir / "stderr"),
            console,
        ) from None
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    wall_s = time.monotonic() - start
    rc_file = ctl / "rc"
    if not rc_file.exists():
        tail = "\n".join(_read_text(console).splitlines()[-15:])
        raise VmError(
            f"VM exited (QEMU status {proc.returncode}) before the command finished; "
            f"QEMU said: {qemu_output.decode(errors='replace').strip()!r}; "
            f"console log {console} ends with:\n{tail}"
        )
    times = [float((ctl / name).read_text()) for name in ("start", "end")]
    return VmResult(
        returncode=int(rc_file.read_text()),
        stdout_bytes=_read_bytes(run_dir / "stdout"),
        stderr_bytes=_read_bytes(run_dir / "stderr"),
        console_log_path=console,
        wall_s=wall_s,
        command_s=times[1] - times[0],
    )


def main(args: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description="Run a command in a small QEMU VM with vcan0 up (real kernel SocketCAN).",
        epilog="example: vcanvm.py -- sh -c 'candump -n 1 vcan0 & sleep 1; "
        "cansend vcan0 123#DEADBEEF; wait'",
    )
    parser.add_argument("--cwd", default=os.getcwd(), help="working directory in the guest")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds (default 120)")
    parser.add_argument("--env", action="append", default=[], metavar="NAME=VALUE")
    parser.add_argument("--writable-dir", help="host directory the guest may write to")
    parser.add_argument("--check", action="store_true", help="only say whether the VM can run")
    parser.add_argument("--prepare", action="store_true", help="only build the cached images")
    parser.add_argument("command", nargs="*", help="command and arguments (after --)")
    opts = parser.parse_args(args)
    reason = unavailable_reason()
    if opts.check or reason:
        print(reason or "vcan VM available", file=sys.stderr)
        return 1 if reason else 0
    try:
        if opts.prepare:
            print("\n".join(str(p) for p in prepare()))
            return 0
        if not opts.command:
            parser.error("no command given")
        bad = [item for item in opts.env if "=" not in item]
        if bad:
            parser.error(f"--env needs NAME=VALUE, got {bad[0]!r}")
        env = dict(item.split("=", 1) for item in opts.env)
        result = run_in_vm(opts.command, opts.cwd, opts.timeout, env, opts.writable_dir)
    except VmError as exc:
        if isinstance(exc, VmTimeoutError):
            sys.stdout.write(exc.stdout)
            sys.stderr.write(exc.stderr)
        print(f"vcanvm: {exc}", file=sys.stderr)
        return 124 if isinstance(exc, VmTimeoutError) else 125
    sys.stdout.buffer.write(result.stdout_bytes)
    sys.stdout.flush()
    sys.stderr.buffer.write(result.stderr_bytes)
    sys.stderr.flush()
    print(
        f"vcanvm: exit status {result.returncode}, {result.wall_s:.1f} s wall "
        f"({result.command_s:.1f} s command), console log {result.console_log_path}",
        file=sys.stderr,
    )
    return result.returncode


if __name__ == "__main__":
    sys.exit(main())
