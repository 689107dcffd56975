"""The systemd units: `systemd-analyze verify` passes and the sandbox's exposure is <= 2.0."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
UNITS = ("packtherm.service", "packtherm-router.service")
ANALYZE = shutil.which("systemd-analyze")
needs_analyze = pytest.mark.skipif(ANALYZE is None, reason="systemd-analyze is not installed")


def installed_copy(tmp_path: Path, unit: str) -> Path:
    """The unit with its ExecStart pointing at this environment's packtherm (verify checks
    that the binary exists)."""
    text = (REPO / "systemd" / unit).read_text()
    exe = Path(sys.executable).with_name("packtherm")
    out = tmp_path / unit
    out.write_text(text.replace("/opt/packtherm/bin/packtherm", str(exe)))
    return out


@needs_analyze
@pytest.mark.parametrize("unit", UNITS)
def test_verify_passes(tmp_path, unit):
    proc = subprocess.run([ANALYZE, "verify", str(installed_copy(tmp_path, unit))],
                          capture_output=True, text=True)  # fmt: skip
    assert proc.returncode == 0 and not proc.stderr.strip(), proc.stderr


@needs_analyze
@pytest.mark.parametrize("unit", UNITS)
def test_security_exposure_is_at_most_2(unit):
    proc = subprocess.run([ANALYZE, "security", "--offline=yes", str(REPO / "systemd" / unit)],
                          capture_output=True, text=True)  # fmt: skip
    level = re.search(r"Overall exposure level for \S+: ([0-9.]+)", proc.stdout)
    assert level is not None, proc.stdout[-500:] + proc.stderr
    assert float(level.group(1)) <= 2.0


def test_the_service_unit_says_what_the_service_needs():
    text = (REPO / "systemd" / "packtherm.service").read_text()
    for line in ("Type=notify", "Restart=on-failure", "RestartPreventExitStatus=78",
                 "StateDirectory=packtherm", "DynamicUser=yes", "ProtectSystem=strict",
                 "NoNewPrivileges=yes",
                 "RestrictAddressFamilies=AF_CAN AF_NETLINK AF_UNIX AF_INET AF_INET6"):  # fmt: skip
        assert f"\n{line}\n" in text, line
    assert re.search(r"\nWatchdogSec=\d+\n", text)
