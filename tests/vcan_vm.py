"""Pytest helper for tests that need a real kernel SocketCAN stack (vcan0 in a QEMU VM).

The runner lives in tools/vcan-vm/vcanvm.py, which is a script directory rather than a
Python package, so it is imported by path. Use the `vcan_vm` fixture: it gives the runner
module (call `vcan_vm.run_in_vm(...)`) and skips, printing the reason, only when QEMU or
a kernel with the vcan module is not installed. Set PACKTHERM_REQUIRE_VCAN_VM=1 (CI does)
to turn that skip into a failure.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
RUNNER_PATH = REPO_ROOT / "tools" / "vcan-vm" / "vcanvm.py"


def load_runner() -> ModuleType:
    """The vcanvm runner module, imported once from RUNNER_PATH."""
    if "vcanvm" in sys.modules:
        return sys.modules["vcanvm"]
    spec = importlib.util.spec_from_file_location("vcanvm", RUNNER_PATH)
    assert spec is not None and spec.loader is not None, RUNNER_PATH
    module = importlib.util.module_from_spec(spec)
    sys.modules["vcanvm"] = module  # dataclasses look their module up in sys.modules
    spec.loader.exec_module(module)
    return module


def unavailable_message(runner: ModuleType, reason: str) -> str:
    """Why the VM tests skip, and how to get the full suite: every package they need."""
    return (
        f"real SocketCAN VM unavailable: {reason}; these tests need the Debian packages "
        f"{', '.join(runner.DEBIAN_PACKAGES)}: run `make vm-deps` as root "
        "(tools/vcan-vm/install-deps.sh)"
    )


@pytest.fixture(scope="session")
def vcan_vm() -> ModuleType:
    """The runner module; skips with the reason when the VM cannot run on this machine."""
    runner = load_runner()
    reason = runner.unavailable_reason()
    if reason is not None:
        message = unavailable_message(runner, reason)
        if os.environ.get("PACKTHERM_REQUIRE_VCAN_VM") == "1":
            pytest.fail(f"{message} (PACKTHERM_REQUIRE_VCAN_VM=1)")
        pytest.skip(message)
    return runner
