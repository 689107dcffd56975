"""`packtherm cooling-sim`'s work on one drive: the controllers on the plant, their figures.

`run_drive_controllers` runs each controller named (thermostat, precool, oracle) on the
same plant, chiller, sensor and load, and returns the traces and the drive's entry of
cooling.json (`drive_entry`): per controller the `Score`, every cooling start judged
against the true future (`judge_starts`), and for precool the lead time the forecast
gave; for the oracle the programme's optimum and the finer relaxation's bound.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from packtherm.models.cell.tecm import Tecm
from packtherm.models.cooling.chiller import ChillerSpec
from packtherm.models.cooling.loop import (
    Controller,
    CoolingCase,
    DriveLoad,
    Trace,
    run_closed_loop,
)
from packtherm.models.cooling.metrics import judge_starts, score
from packtherm.models.cooling.oracle import oracle_schedule
from packtherm.models.cooling.thermostat import Thermostat
from packtherm.models.estimation.replay import SensorSpec
from packtherm.models.forecast.charge_plan import charge_windows
from packtherm.models.numbers import json_number
from packtherm.service.offline.cooling_precool import PrecoolController, precool_config

CONTROLLERS = ("thermostat", "precool", "oracle")


@dataclass(frozen=True)
class CoolingSetup:
    """What every drive shares: the plant, the chiller, the sensor, the thermostat's band."""

    plant: Tecm  # its hA is the pack's passive cooling towards ambient
    chiller: ChillerSpec
    sensor: SensorSpec
    thermostat_hysteresis_k: float = 2.0  # two steps of a 1 degC reading: one would flicker
    horizon_s: int = 120  # the forecast's, for judging starts
    service_settings: Mapping[str, Any] = field(default_factory=dict)  # dotted config keys
    charge_notice_s: float = 0.0  # precool is told each timetabled charge this early (0: never)


def run_drive_controllers(
    setup: CoolingSetup, load: DriveLoad, case: CoolingCase, controllers: tuple[str, ...]
) -> tuple[dict[str, Trace], dict[str, dict[str, Any]]]:
    """Each controller's trace and cooling.json entry on this drive."""
    traces: dict[str, Trace] = {}
    entries: dict[str, dict[str, Any]] = {}
    for name in controllers:
        extra: dict[str, Any] = {}
        leads = None
        if name == "oracle":
            result = oracle_schedule(setup.plant, setup.chiller, load, case)
            trace = result.trace
            extra = {
                "programme_kelvin_minutes": json_number(result.lp_kmin, 4),
                "relaxation_bound_kelvin_minutes": json_number(result.bound_kmin, 4),
            }
        else:
            ctrl: Controller
            if name == "thermostat":
                ctrl = Thermostat(
                    case.limit_c, setup.chiller.max_cooling_w, setup.thermostat_hysteresis_k
                )
            else:
                config = precool_config(
                    setup.plant.pack, setup.plant.cooling_w_per_k, case.limit_c,
                    setup.chiller, setup.sensor, setup.service_settings,
                )  # fmt: skip
                charges = charge_windows(load.time_s, load.speed_kmh, load.current_a)
                ctrl = PrecoolController(config, charges, setup.charge_notice_s)
            trace = run_closed_loop(setup.plant, setup.chiller, load, case, ctrl, setup.sensor)
            if isinstance(ctrl, PrecoolController):
                leads = ctrl.leads_s
        traces[name] = trace
        starts = judge_starts(setup.plant, load, case, trace, setup.chiller, setup.horizon_s, leads)
        false = [s for s in starts if not s.came]
        entries[name] = {
            **{k: _num(v) for k, v in dataclasses.asdict(score(trace, case.limit_c)).items()},
            "starts": len(starts),
            "false_starts": len(false),
            "false_start_energy_kwh": json_number(sum(s.energy_kwh for s in false), 5),
            "lead_times_s": [s.forecast_lead_s for s in starts if s.came]
            if name == "precool"
            else None,
            "true_lead_times_s": [s.true_lead_s for s in starts if s.came],
            "start_list": [{k: _num(v) for k, v in dataclasses.asdict(s).items()} for s in starts],
            **extra,
        }
    return traces, entries


def _num(v: Any) -> Any:
    return json_number(v, 5) if isinstance(v, float) else v
