"""The onboard service's configuration: one YAML file, environment overrides, validation.

The file (`deploy/config/default.yaml` is the bundled example) holds the CAN part read by
`packtherm.drivers.signal_map` (`vehicle_id`, `can`, `sampler`, `signals`) and these
sections, every key optional with the default shown in the bundled file:

    pack:      layout (160S20P), cooling_w_per_k
    cell:      a cell-parameter YAML (default: the bundled cell)
    model:     a NARX model file (default: the bundled model)
    sensor:    step_k (quantisation of the CAN temperature), lag_s, noise_k, offset_k
    estimator: any further estimator setting (packtherm.models.estimation.EstimatorConfig)
    inputs:    a constant for an input the vehicle does not send, e.g. ambient_c: 25.0
    forecast:  scenarios, horizon_s, advice_scenario
    precool:   limit_c, hysteresis_k, min_on_s, min_off_s
    state:     dir, save_every_s, max_age_s
    health:    every_s
    zenoh:     mode, connect, listen, config (a zenoh JSON5 file)

Precedence, highest first: command-line flags, environment variables, the file, the
defaults. Every scalar setting `section.key` can be set as `PACKTHERM_SECTION_KEY` (e.g.
`PACKTHERM_PRECOOL_LIMIT_C=33`, `PACKTHERM_STATE_DIR=/var/lib/packtherm`), lists as
comma-separated values (`PACKTHERM_ZENOH_CONNECT=tcp/10.0.0.1:7447`), and
`PACKTHERM_VEHICLE_ID`, `PACKTHERM_CAN_INTERFACE`, `PACKTHERM_CAN_CHANNEL`. A bad value
is one `ConfigError` line naming the file or variable, the key and the value (the service
exits with 78, EX_CONFIG).
"""

from __future__ import annotations

import copy
import dataclasses
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from packtherm.deploy import DEFAULT_CELL, DEFAULT_CONFIG, DEFAULT_MODEL, bundled
from packtherm.drivers.signal_map import CanConfig, SignalMapError, parse_can_config
from packtherm.drivers.yaml_file import read_yaml_mapping
from packtherm.drivers.zenoh_session import MODES, ZenohSettings
from packtherm.models.cell.tecm import PackLayout
from packtherm.models.document import Fields, nearest
from packtherm.models.forecast.precool import PrecoolSettings
from packtherm.models.vehicle_inputs import OPTIONAL_INPUTS, PLAN_INPUTS, VEHICLE_INPUTS
from packtherm.service.environment import OTHER_ENV

ENV_PREFIX = "PACKTHERM_"
CAN_SECTIONS = ("vehicle_id", "can", "sampler", "signals")
REQUIRED_INPUTS = ("current_a",)
# section -> key -> default: the one statement of the defaults (deploy/config/default.yaml
# documents the same values; a test holds the two equal)
SECTIONS: dict[str, dict[str, Any]] = {
    "pack": {"layout": "160S20P", "cooling_w_per_k": 0.0},
    "cell": {},
    "model": {},
    "sensor": {"step_k": 0.5, "lag_s": 0.0, "noise_k": 0.02, "offset_k": 0.0},
    "estimator": {},
    "inputs": {},
    "forecast": {"scenarios": ["heat-average", "recent"], "horizon_s": 120, "advice_scenario": ""},
    "precool": dataclasses.asdict(PrecoolSettings()),
    "state": {"dir": "", "save_every_s": 10.0, "max_age_s": 900.0},
    "health": {"every_s": 5.0},
    "zenoh": {"mode": "peer", "connect": [], "listen": None, "config": None},
}
FILE_KEYS = ("cell", "model")  # a path string, not a section
LIST_KEYS = {("forecast", "scenarios"), ("zenoh", "connect"), ("zenoh", "listen")}


class ConfigError(ValueError):
    """The service configuration is unusable; the message names the source, key and value."""


@dataclass(frozen=True)
class ServiceConfig:
    """Everything `packtherm run` needs, validated."""

    source: str
    can: CanConfig
    pack: PackLayout
    cooling_w_per_k: float
    cell_path: Path
    model_path: Path
    estimator: dict[str, Any]  # EstimatorConfig fields (sensor section folded in)
    input_constants: dict[str, float]  # for inputs the vehicle does not send
    scenarios: tuple[str, ...]
    horizon_s: int
    advice_scenario: str
    precool: PrecoolSettings
    state_dir: Path
    save_every_s: float
    state_max_age_s: float
    health_every_s: float
    zenoh: ZenohSettings

    @property
    def vehicle_id(self) -> str:
        return self.can.vehicle_id

    def missing_inputs(self) -> dict[str, str]:
        """Inputs the signal map does not feed, and what the service does instead (not the
        optional `cooling_w`: a vehicle without an active cooler sends none, and 0 is right)."""
        out = {}
        for name in VEHICLE_INPUTS:
            if name in self.can.signals or name in OPTIONAL_INPUTS:
                continue
            if name in self.input_constants:
                out[name] = f"constant {self.input_constants[name]:g}"
            elif name == "temp_c":
                out[name] = "no temperature measurement: the TECM runs open loop from ambient"
            elif name == "voltage_v":
                out[name] = "no voltage measurement: SOC and resistance from the BMS SOC only"
            elif name == "soc_pct":
                out[name] = "no BMS SOC: SOC from the OCV at rest and the voltage"
            else:
                out[name] = "not used (held at 0)"
        return out


def load_config(
    path: str | Path | None = None,
    env: Mapping[str, str] | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> ServiceConfig:
    """Read the file (default: the bundled one), apply `env` then `overrides` (dotted keys,
    e.g. {"zenoh.connect": [...]} from flags), and validate."""
    path = Path(path) if path is not None else bundled(DEFAULT_CONFIG)
    doc = read_yaml_mapping(path, ConfigError)
    doc = apply_env(doc, os.environ if env is None else env, path)
    for dotted, value in (overrides or {}).items():
        _set(doc, dotted, value)
    try:
        return parse_config(doc, path)
    except SignalMapError as exc:
        raise ConfigError(str(exc)) from None


def apply_env(doc: dict[str, Any], env: Mapping[str, str], path: Path) -> dict[str, Any]:
    """A copy of `doc` with every `PACKTHERM_SECTION_KEY` applied (module docstring)."""
    doc = copy.deepcopy(doc)
    targets = {"VEHICLE_ID": ("vehicle_id",), "CAN_INTERFACE": ("can", "interface"),
               "CAN_CHANNEL": ("can", "channel")}  # fmt: skip
    for section, keys in SECTIONS.items():
        if section in FILE_KEYS:
            targets[section.upper()] = (section,)
        for key in keys:
            targets[f"{section}_{key}".upper()] = (section, key)
    for name, text in env.items():
        if not name.startswith(ENV_PREFIX) or name in OTHER_ENV:
            continue
        if name[len(ENV_PREFIX) :] not in targets:
            known = [ENV_PREFIX + t for t in targets]
            raise ConfigError(
                f"{name}: names no configuration key{nearest(name, known)} "
                f"(variables: {ENV_PREFIX}<SECTION>_<KEY>, e.g. {ENV_PREFIX}PRECOOL_LIMIT_C)"
            )
        where = targets[name[len(ENV_PREFIX) :]]
        default = SECTIONS.get(where[0], {}).get(where[1]) if len(where) == 2 else None
        _set(doc, ".".join(where), _parse_env(name, text, where, default))
    return doc


def _parse_env(name: str, text: str, where: tuple[str, ...], default: Any) -> Any:
    if tuple(where) in LIST_KEYS:
        return [p.strip() for p in text.split(",") if p.strip()]
    if isinstance(default, bool):
        if text.lower() not in ("1", "0", "true", "false", "yes", "no"):
            raise ConfigError(f"{name}: must be true or false, got {text!r}")
        return text.lower() in ("1", "true", "yes")
    if isinstance(default, int | float) and not isinstance(default, bool):
        try:
            return type(default)(text) if isinstance(default, float) else int(text)
        except ValueError:
            raise ConfigError(f"{name}: must be a number, got {text!r}") from None
    return text


def _set(doc: dict[str, Any], dotted: str, value: Any) -> None:
    keys = dotted.split(".")
    node = doc
    for key in keys[:-1]:
        if not isinstance(node.get(key), dict):
            node[key] = {}
        node = node[key]
    node[keys[-1]] = value


def parse_config(doc: dict[str, Any], path: Path) -> ServiceConfig:
    """Validate a parsed config (after overrides); paths are relative to the file."""
    f = Fields(doc, ConfigError, str(path))
    f.reject_unknown((*CAN_SECTIONS, *SECTIONS))
    can = parse_can_config(doc, path)
    missing = [n for n in REQUIRED_INPUTS if n not in can.signals]
    if missing:
        raise f.fail("signals", f"must map {', '.join(missing)} (the model's input)")
    plan = [n for n in PLAN_INPUTS if n in can.signals]
    if plan and len(plan) < len(PLAN_INPUTS):  # a part of a plan is never a plan
        lacking = ", ".join(n for n in PLAN_INPUTS if n not in plan)
        raise f.fail(
            "signals", f"maps {', '.join(plan)} but not {lacking}: a charge plan needs all three"
        )
    sections = {}
    for name, defaults in SECTIONS.items():
        if name in FILE_KEYS:
            continue
        sec = f.section(name, {}, defaults=defaults)
        if name not in ("estimator", "inputs"):
            sec.reject_unknown(defaults)
        sections[name] = sec
    pack_s = sections["pack"]
    try:
        pack = PackLayout.parse(pack_s.text("layout"))
    except ValueError as exc:
        raise pack_s.fail("layout", str(exc)) from None
    cooling = pack_s.number("cooling_w_per_k", ge=0)
    cell_path = _file(f, "cell", path, DEFAULT_CELL)
    model_path = _file(f, "model", path, DEFAULT_MODEL)
    estimator = _estimator(sections["sensor"], sections["estimator"])
    inputs = sections["inputs"]
    inputs.reject_unknown(VEHICLE_INPUTS)
    constants = {k: inputs.number(k) for k in inputs.doc}
    fc = sections["forecast"]
    scenarios = _string_list(fc, "scenarios")
    if not scenarios:
        raise fc.fail("scenarios", "must name at least one scenario")
    horizon = int(fc.number("horizon_s", integer=True, ge=10, le=600))
    advice = fc.raw("advice_scenario") or scenarios[0]
    if advice not in scenarios:
        raise fc.fail(
            "advice_scenario", f"must be one of the scenarios {scenarios}, got {advice!r}"
        )
    pc = sections["precool"]
    precool = PrecoolSettings(
        limit_c=pc.number("limit_c", ge=-40, le=100),
        hysteresis_k=pc.number("hysteresis_k", ge=0, le=10),
        min_on_s=pc.number("min_on_s", ge=0),
        min_off_s=pc.number("min_off_s", ge=0),
        min_power_w=pc.number("min_power_w", ge=0),
        sigma_margin=pc.number("sigma_margin", ge=0, le=10),
        cooler_tau_s=pc.number("cooler_tau_s", ge=0, le=3600),
    )
    st = sections["state"]
    state_dir = _state_dir(st, path)
    zenoh = _zenoh(sections["zenoh"], path)
    return ServiceConfig(
        source=str(path),
        can=can,
        pack=pack,
        cooling_w_per_k=cooling,
        cell_path=cell_path,
        model_path=model_path,
        estimator=estimator,
        input_constants=constants,
        scenarios=tuple(scenarios),
        horizon_s=horizon,
        advice_scenario=advice,
        precool=precool,
        state_dir=state_dir,
        save_every_s=st.number("save_every_s", gt=0),
        state_max_age_s=st.number("max_age_s", gt=0),
        health_every_s=sections["health"].number("every_s", ge=1),
        zenoh=zenoh,
    )


def _file(f: Fields, key: str, path: Path, default: str) -> Path:
    value = f.raw(key, None)
    if value is None:
        return bundled(default)
    if not isinstance(value, str) or not value:
        raise f.fail(key, f"must be a file path, got {value!r}")
    resolved = (path.parent / value).resolve()
    if not resolved.is_file():
        raise f.fail(key, f"file not found: {resolved}")
    return resolved


def _estimator(sensor: Fields, extra: Fields) -> dict[str, Any]:
    from packtherm.models.estimation import EstimatorConfig, EstimatorConfigError

    settings = {
        "sensor_step_k": sensor.number("step_k", ge=0),
        "sensor_lag_s": sensor.number("lag_s", ge=0),
        "sensor_noise_k": sensor.number("noise_k", ge=0),
        "sensor_offset_k": sensor.number("offset_k"),
        **dict(extra.doc),
    }
    try:
        EstimatorConfig.from_dict(settings)
    except (EstimatorConfigError, TypeError) as exc:
        raise ConfigError(f"{extra.origin}: {extra.path}: {exc}") from None
    return settings


def _string_list(f: Fields, key: str) -> list[str]:
    value = f.raw(key)
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        raise f.fail(key, f"must be a list of names, got {value!r}")
    return list(value)  # a copy: never the defaults' own list


def _state_dir(st: Fields, path: Path) -> Path:
    value = st.raw("dir") or os.environ.get("STATE_DIRECTORY", "").split(":")[0]
    if not value:
        base = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
        return Path(base) / "packtherm"
    if not isinstance(value, str):
        raise st.fail("dir", f"must be a directory path, got {value!r}")
    return (path.parent / value).resolve()


def _zenoh(z: Fields, path: Path) -> ZenohSettings:
    mode = z.text("mode", choices=MODES)
    connect = _string_list(z, "connect")
    listen = z.raw("listen")
    if listen is not None:
        listen = _string_list(z, "listen")
    file = z.raw("config")
    config_file = None
    if file is not None:
        if not isinstance(file, str):
            raise z.fail("config", f"must be a zenoh JSON5 file path, got {file!r}")
        config_file = (path.parent / file).resolve()
        if not config_file.is_file():
            raise z.fail("config", f"file not found: {config_file}")
    try:
        return ZenohSettings(
            mode=mode,
            connect=tuple(connect),
            listen=None if listen is None else tuple(listen),
            config_file=config_file,
        )
    except ValueError as exc:
        raise z.fail("connect", str(exc)) from None
