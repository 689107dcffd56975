"""Throwaway TLS certificates for Zenoh tests, made with openssl: a fleet CA, the depot
router's certificate (for 127.0.0.1 and localhost) and one client certificate per common
name; `rogue_*` are signed by another CA. EC P-256, valid for a day."""

from __future__ import annotations

import subprocess
from pathlib import Path

EXT = (
    "subjectAltName=DNS:localhost,IP:127.0.0.1\nbasicConstraints=CA:FALSE\n"
    "keyUsage=digitalSignature\nextendedKeyUsage=serverAuth,clientAuth\n"
)
KEY = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]


def _ssl(*args: str, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True)


def make_ca(out: Path, name: str) -> None:
    _ssl("req", "-x509", *KEY, "-keyout", f"{name}.key", "-out", f"{name}.pem", "-days", "1",
         "-subj", f"/CN={name}", cwd=out)  # fmt: skip


def make_cert(out: Path, cn: str, ca: str = "ca", file: str | None = None) -> None:
    """`{file or cn}.pem` and `.key`, CN `cn`, signed by `{ca}.pem`."""
    file = file or cn
    (out / "ext.cnf").write_text(EXT)
    _ssl("req", *KEY, "-keyout", f"{file}.key", "-out", f"{file}.csr", "-subj", f"/CN={cn}",
         cwd=out)  # fmt: skip
    _ssl("x509", "-req", "-in", f"{file}.csr", "-CA", f"{ca}.pem", "-CAkey", f"{ca}.key",
         "-CAcreateserial", "-out", f"{file}.pem", "-days", "1", "-extfile", "ext.cnf",
         cwd=out)  # fmt: skip


def fleet(out: Path, clients: tuple[str, ...] = ("bus-001", "bus-002", "depot")) -> Path:
    """The fleet CA, the router's certificate, the clients', and a rogue CA's 'bus-001'."""
    out.mkdir(parents=True, exist_ok=True)
    make_ca(out, "ca")
    for cn in ("depot-router", *clients):
        make_cert(out, cn)
    make_ca(out, "rogue-ca")
    make_cert(out, "bus-001", ca="rogue-ca", file="rogue")
    return out
