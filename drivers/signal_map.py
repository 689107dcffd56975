"""The CAN part of the service configuration: bus, DBC and which DBC signal feeds which input.

Format (YAML; other top-level sections belong to other parts of the service)::

    vehicle_id: bus-001
    can:
      interface: socketcan        # any python-can interface name
      channel: vcan0
      dbc: ../can/packtherm.dbc   # relative to this file
      # further keys go to python-can's Bus: its options for this interface (bitrate, fd,
      # receive_own_messages, ...); any other key is refused
    sampler:
      stale_after_s: 2.0
    signals:                      # input (drive-log column) -> DBC signal
      current_a: {message: BMS_PackStatus, signal: PackCurrent, scale: 1.0, offset: 0.0,
                  min: -1500, max: 1500, sample: mean}

The value used is `decoded physical value * scale + offset` (so a foreign DBC's sign or
unit convention is fixed here, e.g. `scale: -1` for discharge-negative current or
`offset: -273.15` for kelvin); `min`/`max` bound the valid range of that used value and
default to the DBC signal's own range with the scale and offset applied (a negative scale
swaps its ends; `check_against_dbc` fills them in, and says which came from the DBC);
`sample` is `latest` (default) or `mean` over the second. Validation names the field and
the value it rejects, once, in one line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from packtherm.drivers.yaml_file import read_yaml_mapping
from packtherm.models.document import Fields
from packtherm.models.vehicle_inputs import VEHICLE_INPUTS

from .bus_options import bus_option_names

SAMPLE_MODES = ("latest", "mean")
CAN_KEYS = ("interface", "channel", "dbc")  # and the python-can options of the interface
SIGNAL_KEYS = ("message", "signal", "scale", "offset", "min", "max", "sample")
SAMPLER_KEYS = ("stale_after_s",)
DEFAULT_STALE_AFTER_S = 2.0
# a vehicle id is one chunk of the zenoh keys `vehicle/{id}/...` and the state file's name:
# a '/' would split the key, '*', '$', '?', '#' widen it, a leading '@' hides it from '**'
VEHICLE_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
VEHICLE_ID_RULE = (
    "must be 1-64 letters, digits, '-', '_' or '.', starting with a letter or digit "
    "(it is a chunk of the zenoh keys vehicle/{id}/... and names the state file)"
)


class SignalMapError(ValueError):
    """The CAN configuration is invalid; the message names the file, field and value."""


@dataclass(frozen=True)
class SignalSpec:
    """Where one model input comes from and how its raw DBC value becomes the used value.

    `min`/`max` None: not in the config, to be taken from the DBC (`check_against_dbc`);
    `range_from_dbc` says that it was.
    """

    input: str
    message: str
    signal: str
    min: float | None
    max: float | None
    scale: float = 1.0
    offset: float = 0.0
    sample: str = "latest"
    range_from_dbc: bool = False


@dataclass(frozen=True)
class CanConfig:
    vehicle_id: str
    interface: str
    channel: str | None
    dbc_path: Path
    stale_after_s: float
    signals: dict[str, SignalSpec]  # in VEHICLE_INPUTS order, mapped inputs only
    bus_options: dict[str, Any] = field(default_factory=dict)  # passed to can.Bus


def load_can_config(path: str | Path) -> CanConfig:
    """Read and validate the config file (not yet against the DBC: see `check_against_dbc`)."""
    path = Path(path)
    doc = read_yaml_mapping(path, SignalMapError)
    return parse_can_config(doc, path)


def parse_can_config(doc: Any, path: Path) -> CanConfig:
    """Validate a parsed config document; `path` names it in errors and anchors `can.dbc`."""
    f = Fields(doc, SignalMapError, str(path))
    vehicle_id = f.text("vehicle_id")
    if not VEHICLE_ID.fullmatch(vehicle_id):
        raise f.fail("vehicle_id", f"{VEHICLE_ID_RULE}, got {vehicle_id!r}")
    can_doc = f.section("can")
    options = dict(can_doc.doc)
    interface = options.pop("interface", None)
    if not isinstance(interface, str) or not interface:
        raise can_doc.fail("interface", f"must be a python-can interface name, got {interface!r}")
    channel = options.pop("channel", None)
    if channel is not None and not isinstance(channel, str | int):
        raise can_doc.fail("channel", f"must be a string, got {channel!r}")
    dbc = options.pop("dbc", None)
    if not isinstance(dbc, str) or not dbc:
        raise can_doc.fail("dbc", f"must be a path to a DBC file, got {dbc!r}")
    dbc_path = (path.parent / dbc).resolve()
    if not dbc_path.is_file():
        raise can_doc.fail("dbc", f"file not found: {dbc_path}")
    can_doc.reject_unknown((*CAN_KEYS, *sorted(bus_option_names(interface))))

    sampler = f.section("sampler", {})
    sampler.reject_unknown(SAMPLER_KEYS)
    stale = sampler.number("stale_after_s", DEFAULT_STALE_AFTER_S, gt=0)

    signals_doc = f.section("signals")
    if not signals_doc.doc:
        raise f.fail(
            "signals", "maps no input (need at least one of " + ", ".join(VEHICLE_INPUTS) + ")"
        )
    for name in signals_doc.doc:
        if name not in VEHICLE_INPUTS:
            raise signals_doc.fail(name, f"unknown input (known: {', '.join(VEHICLE_INPUTS)})")
    signals = {
        name: _signal(name, signals_doc.section(name))
        for name in VEHICLE_INPUTS
        if name in signals_doc.doc
    }
    return CanConfig(
        vehicle_id=vehicle_id,
        interface=interface,
        channel=None if channel is None else str(channel),
        dbc_path=dbc_path,
        stale_after_s=stale,
        signals=signals,
        bus_options=options,
    )


def _signal(name: str, spec: Fields) -> SignalSpec:
    spec.reject_unknown(SIGNAL_KEYS)
    message = spec.text("message")
    signal = spec.text("signal")
    lo = spec.number("min", None) if spec.has("min") else None
    hi = spec.number("max", None) if spec.has("max") else None
    if lo is not None and hi is not None and not lo < hi:
        raise spec.fail("max", f"must be greater than min ({lo!r}), got {hi!r}")
    scale = spec.number("scale", 1.0)
    if scale == 0:
        raise spec.fail("scale", "must not be 0")
    offset = spec.number("offset", 0.0)
    sample = spec.text("sample", "latest", choices=SAMPLE_MODES)
    return SignalSpec(name, message, signal, lo, hi, scale, offset, sample)


def check_against_dbc(
    signals: dict[str, SignalSpec], db: Any, config_name: str = "config", dbc_name: str = "DBC"
) -> dict[str, SignalSpec]:
    """Every mapped message and signal exists in the (cantools) database; returns the
    signals with a `min`/`max` the config left out taken from the DBC signal's range
    (minimum/maximum x scale + offset, ends swapped for a negative scale)."""
    names = {m.name: m for m in db.messages}
    resolved = {}
    for name, spec in signals.items():
        message = names.get(spec.message)
        if message is None:
            raise SignalMapError(
                f"{config_name}: signals.{name}.message: no message {spec.message!r} in "
                f"{dbc_name} (has: {', '.join(sorted(names))})"
            )
        by_name = {s.name: s for s in message.signals}
        if spec.signal not in by_name:
            raise SignalMapError(
                f"{config_name}: signals.{name}.signal: no signal {spec.signal!r} in message "
                f"{spec.message} of {dbc_name} (has: {', '.join(by_name)})"
            )
        resolved[name] = _with_dbc_range(spec, by_name[spec.signal], config_name, dbc_name)
    return resolved


def _with_dbc_range(spec: SignalSpec, sig: Any, config_name: str, dbc_name: str) -> SignalSpec:
    if spec.min is not None and spec.max is not None:
        return spec
    where = f"{config_name}: signals.{spec.input}"
    if sig.minimum is None or sig.maximum is None:
        key = "min" if spec.min is None else "max"
        raise SignalMapError(
            f"{where}.{key}: missing, and {dbc_name} gives {spec.message}.{spec.signal} no "
            "range to default to (set min and max: the valid range of the used value)"
        )
    lo, hi = sorted(
        (sig.minimum * spec.scale + spec.offset, sig.maximum * spec.scale + spec.offset)
    )
    lo = lo if spec.min is None else spec.min
    hi = hi if spec.max is None else spec.max
    if not lo < hi:
        raise SignalMapError(
            f"{where}.{'max' if spec.max is not None else 'min'}: the range [{lo!r}, {hi!r}] "
            f"(partly from {dbc_name}) is empty"
        )
    return replace(spec, min=float(lo), max=float(hi), range_from_dbc=True)
