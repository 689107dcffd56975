"""The PACKTHERM_ environment variables that are not configuration keys, and who reads them.

Every other `PACKTHERM_<SECTION>_<KEY>` sets a key of the service configuration
(`packtherm.service.onboard.config`), which refuses a variable that names no key.
"""

from __future__ import annotations

CACHE_ENV = "PACKTHERM_CACHE_DIR"
OTHER_ENV = {
    CACHE_ENV: "the physics-reference cache (packtherm.service.offline.reference_cache)",
    "PACKTHERM_REQUIRE_VCAN_VM": "the tests: the real-SocketCAN VM test must run",
    "PACKTHERM_VCAN_VM_CACHE": "tools/vcan-vm: where the VM's kernel is kept",
    "PACKTHERM_REQUIRE_BROWSER": "the tests: the dashboard's headless-Chromium test must run",
    "PACKTHERM_DASHBOARD_PNG": "the tests: where to copy the dashboard's screenshot",
    "PACKTHERM_VSS_SPEC": "the tests: a COVESA VSS 6.0 spec/ folder to validate the overlay against",
}
