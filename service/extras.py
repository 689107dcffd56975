"""Optional dependencies (the package's extras): installed, at a version packtherm supports.

A command that needs one (`reference` needs PyBaMM, `train` needs torch) says so with
`set_defaults(needs=(...))`; the command line calls `require` for each before running it
and runs it inside `api_guard`, so a missing package, one outside the range
`pyproject.toml` declares, or one whose API no longer fits is one line naming the
package and the version found, never a traceback.
"""

from __future__ import annotations

import contextlib
import importlib.metadata as metadata
import importlib.util
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from packtherm.service.errors import UserError


@dataclass(frozen=True)
class Extra:
    distribution: str  # the name pip knows
    module: str  # the name it imports as
    extra: str  # packtherm's extra that installs it
    adapters: tuple[str, ...]  # packtherm's modules that call its API


EXTRAS = {
    "pybamm": Extra("pybamm", "pybamm", "reference", ("packtherm/models/reference/",)),
    "torch": Extra("torch", "torch", "train",
                   ("packtherm/models/forecast/train_lm", "packtherm/models/forecast/torch_narx")),
    "aiohttp": Extra("aiohttp", "aiohttp", "dashboard", ("packtherm/service/dashboard/",)),
    "kuksa-client": Extra("kuksa-client", "kuksa_client", "kuksa",
                          ("packtherm/drivers/kuksa_sink",)),
}  # fmt: skip
# A type error or a missing attribute inside the package or its adapters means its API
# changed; any other exception is the command's own and passes through.
API_ERRORS = (TypeError, AttributeError, ImportError, NotImplementedError)


class ExtraError(UserError):
    """An optional dependency is missing, outside the supported range, or incompatible."""


def declared_range(distribution: str) -> str:
    """The version range packtherm's metadata declares for `distribution` ('' if none)."""
    from packaging.requirements import Requirement

    try:
        requires = metadata.requires("packtherm") or []
    except metadata.PackageNotFoundError:  # a tree that is not installed
        return ""
    for text in requires:
        req = Requirement(text)
        if req.name.lower() == distribution.lower():
            return str(req.specifier)
    return ""


def installed_version(distribution: str) -> str | None:
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


def require(name: str) -> str:
    """The installed version of the extra's package; `ExtraError` if it is unusable."""
    from packaging.specifiers import SpecifierSet
    from packaging.version import InvalidVersion, Version

    extra = EXTRAS[name]
    hint = f"pip install 'packtherm[{extra.extra}]'"
    found = installed_version(extra.distribution)
    if found is None or importlib.util.find_spec(extra.module) is None:
        raise ExtraError(f"this command needs {extra.distribution}, which is not installed: {hint}")
    supported = declared_range(extra.distribution)
    try:
        ok = not supported or Version(found) in SpecifierSet(supported, prereleases=True)
    except InvalidVersion:
        ok = False
    if not ok:
        raise ExtraError(
            f"{extra.distribution} {found} is installed; packtherm supports "
            f"{extra.distribution}{supported} ({hint} installs one)"
        )
    return found


@contextlib.contextmanager
def api_guard(names: Iterable[str]) -> Iterator[None]:
    """Turn an API error raised in one of the packages (or in packtherm's calls into it)
    into one line naming the package and its version."""
    extras = [EXTRAS[n] for n in names]
    try:
        yield
    except API_ERRORS as exc:
        extra = _raised_in(exc, extras)
        if extra is None:
            raise
        found = installed_version(extra.distribution) or "?"
        raise ExtraError(
            f"{extra.distribution} {found}: its API does not fit packtherm "
            f"({type(exc).__name__}: {exc}); packtherm is tested with the version in "
            "constraints.txt"
        ) from None


def _raised_in(exc: BaseException, extras: list[Extra]) -> Extra | None:
    frames = []
    tb = exc.__traceback__
    while tb is not None:
        frames.append(Path(tb.tb_frame.f_code.co_filename).as_posix())
        tb = tb.tb_next
    for extra in extras:
        spec = importlib.util.find_spec(extra.module)
        roots = (
            [Path(p).as_posix() for p in (spec.submodule_search_locations or [])] if spec else []
        )
        for frame in frames:
            if any(frame.startswith(r) for r in roots) or any(
                _in_adapter(frame, a) for a in extra.adapters
            ):
                return extra
    return None


def _in_adapter(frame: str, adapter: str) -> bool:
    """`adapter` names an installed module path (packtherm/models/reference/); in a source
    tree the folders are models/, drivers/, service/ without the packtherm prefix."""
    tail = adapter.removeprefix("packtherm/")
    return adapter in frame or f"/{tail}" in frame
