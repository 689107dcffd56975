"""Cell parameters of the TECM: a validated data file, and fast lookups into it.

File format (YAML, `schema: packtherm.cell/1`), SI units with the unit in every name::

    capacity_ah, nominal_voltage_v, voltage_min_v, voltage_max_v, mass_kg,
    specific_heat_j_per_kgk                      scalars (paper Table 1)
    grid: {soc: [...], temp_c: [...], current_a: [...]}   strictly increasing axes
    current_dependence: table | butler_volmer
    tables: {r0_ohm, r1_ohm, r2_ohm, c1_f, c2_f}  each [soc][temp][current] (paper eq. 4)
    butler_volmer:                               each [soc][temp]
        {r0_inf_ohm, r0_ct_ohm, r0_iref_a, r1_..., r2_..., c1_f, c2_f}
    ocv: {soc: [...], temp_c: [...], ocv_v: [soc][temp], docv_dt_v_per_k: [soc]}
    description, sources, provenance, identification, notes
                                                 free-form metadata (citations, how made)

Any other key is an error that lists the known ones (a typo in an optional key must not
silently change the model).

With `current_dependence: butler_volmer` each resistance follows the symmetric
Butler-Volmer charge-transfer form R(|I|) = R_inf + R_ct * asinh(x)/x, x = |I|/I_ref
(I_ref = 2 i0): R -> R_inf + R_ct at small current and falls smoothly with current, so
currents beyond the tested range extrapolate physically instead of being clamped. The
table's current axis is then only documentation of the tested range.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..document import Fields
from . import flags as fl
from .interp import Bilinear, Trilinear

SCHEMA = "packtherm.cell/1"
RC_NAMES = ("r0_ohm", "r1_ohm", "r2_ohm", "c1_f", "c2_f")
BV_NAMES = (
    "r0_inf_ohm", "r0_ct_ohm", "r0_iref_a",
    "r1_inf_ohm", "r1_ct_ohm", "r1_iref_a",
    "r2_inf_ohm", "r2_ct_ohm", "r2_iref_a",
    "c1_f", "c2_f",
)  # fmt: skip
SCALARS = (
    "capacity_ah",
    "nominal_voltage_v",
    "voltage_min_v",
    "voltage_max_v",
    "mass_kg",
    "specific_heat_j_per_kgk",
)


class CellParameterError(ValueError):
    """A cell-parameter file or set is invalid; the message names the field."""


def butler_volmer_factor(x: float) -> float:
    """asinh(x)/x, the Butler-Volmer shape of resistance against current (1 at x = 0)."""
    if x < 1e-4:
        return 1.0 - x * x / 6.0
    return math.asinh(x) / x


def butler_volmer_factor_many(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Vectorised `butler_volmer_factor`."""
    x = np.asarray(x, dtype=float)
    safe = np.where(x < 1e-4, 1.0, x)
    return np.where(x < 1e-4, 1.0 - x * x / 6.0, np.arcsinh(safe) / safe)


@dataclass(frozen=True)
class CellParameters:
    """One cell's TECM parameters (all cells of a pack are assumed identical)."""

    name: str
    capacity_ah: float
    nominal_voltage_v: float
    voltage_min_v: float
    voltage_max_v: float
    mass_kg: float
    specific_heat_j_per_kgk: float
    soc_axis: NDArray[np.float64]
    temp_axis_c: NDArray[np.float64]
    current_axis_a: NDArray[np.float64]
    current_dependence: str
    tables: dict[str, NDArray[np.float64]]
    butler_volmer: dict[str, NDArray[np.float64]]
    ocv_soc_axis: NDArray[np.float64]
    ocv_temp_axis_c: NDArray[np.float64]
    ocv_v: NDArray[np.float64]
    docv_dt_v_per_k: NDArray[np.float64]
    metadata: dict[str, Any] = field(default_factory=dict)
    # lookups built from the tables once (frozen: set in __post_init__)
    _rc: Trilinear = field(init=False, repr=False, compare=False)  # table mode
    _bv: Bilinear = field(init=False, repr=False, compare=False)  # Butler-Volmer mode
    _ocv: Bilinear = field(init=False, repr=False, compare=False)
    _docv_axis: list[float] = field(init=False, repr=False, compare=False)
    _docv: list[float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _validate(self)
        grid = (self.soc_axis, self.temp_axis_c)
        if self.current_dependence == "table":
            stacked = np.stack([self.tables[n] for n in RC_NAMES], axis=-1)
            object.__setattr__(self, "_rc", Trilinear(*grid, self.current_axis_a, stacked))
        else:
            stacked = np.stack([self.butler_volmer[n] for n in BV_NAMES], axis=-1)
            object.__setattr__(self, "_bv", Bilinear(*grid, stacked))
        ocv = Bilinear(self.ocv_soc_axis, self.ocv_temp_axis_c, self.ocv_v[:, :, None])
        object.__setattr__(self, "_ocv", ocv)
        object.__setattr__(self, "_docv_axis", self.ocv_soc_axis.tolist())
        object.__setattr__(self, "_docv", self.docv_dt_v_per_k.tolist())

    @property
    def thermal_mass_j_per_k(self) -> float:
        """m c of one cell."""
        return self.mass_kg * self.specific_heat_j_per_kgk

    def rc_at(self, soc: float, temp_c: float, current_abs_a: float) -> tuple[list[float], int]:
        """[R0, R1, R2, C1, C2] at one operating point, and grid flags (clamped, never NaN)."""
        values, _, flags = self.rc_step_at(soc, temp_c, current_abs_a, current_abs_a)
        return values, flags

    def rc_step_at(
        self, soc: float, temp_c: float, current_rms_a: float, current_end_abs_a: float
    ) -> tuple[list[float], float, int]:
        """What one TECM step needs: [R0, R1, R2, C1, C2] at the step's RMS current (the RC
        update and the heat), R0 at the end-of-step current (the terminal voltage's ohmic
        drop, which belongs to the instantaneous current), and the grid flags."""
        if self.current_dependence == "table":
            v, os_, ot, oi = self._rc.at(soc, temp_c, current_rms_a)
            flags = (fl.SOC_GRID if os_ else 0) | (fl.TEMP_GRID if ot else 0)
            if current_end_abs_a == current_rms_a:
                return v, v[0], flags | (fl.CURRENT_GRID if oi else 0)
            end, _, _, oe = self._rc.at(soc, temp_c, current_end_abs_a)
            return v, end[0], flags | (fl.CURRENT_GRID if oi or oe else 0)
        b, os_, ot = self._bv.at(soc, temp_c)
        bvf = butler_volmer_factor
        out = [
            b[0] + b[1] * bvf(current_rms_a / b[2]),
            b[3] + b[4] * bvf(current_rms_a / b[5]),
            b[6] + b[7] * bvf(current_rms_a / b[8]),
            b[9],
            b[10],
        ]
        r0_end = (
            out[0]
            if current_end_abs_a == current_rms_a
            else b[0] + b[1] * bvf(current_end_abs_a / b[2])
        )
        return out, r0_end, (fl.SOC_GRID if os_ else 0) | (fl.TEMP_GRID if ot else 0)

    def rc_at_many(self, soc, temp_c, current_abs_a) -> tuple[NDArray[np.float64], NDArray]:
        """Vectorised `rc_at`: (N, 5) array of [R0, R1, R2, C1, C2] and int flags (N,)."""
        values, _, flags = self.rc_step_at_many(soc, temp_c, current_abs_a, current_abs_a)
        return values, flags

    def rc_step_at_many(self, soc, temp_c, current_rms_a, current_end_abs_a):
        """Vectorised `rc_step_at`: (N, 5) values, (N,) R0 at the end current, (N,) flags."""
        soc, temp_c, cur, end = (
            np.asarray(a, dtype=float) for a in (soc, temp_c, current_rms_a, current_end_abs_a)
        )
        if self.current_dependence == "table":
            v, os_, ot, oi = self._rc.at_many(soc, temp_c, cur)
            v_end, _, _, oe = self._rc.at_many(soc, temp_c, end)
            flags = os_ * fl.SOC_GRID | ot * fl.TEMP_GRID | (oi | oe) * fl.CURRENT_GRID
            return v, v_end[:, 0], flags.astype(np.int64)
        b, os_, ot = self._bv.at_many(soc, temp_c)
        out = np.empty((len(soc), 5))
        for k in range(3):
            out[:, k] = b[:, 3 * k] + b[:, 3 * k + 1] * butler_volmer_factor_many(
                cur / b[:, 3 * k + 2]
            )
        out[:, 3:] = b[:, 9:]
        r0_end = b[:, 0] + b[:, 1] * butler_volmer_factor_many(end / b[:, 2])
        return out, r0_end, (os_ * fl.SOC_GRID | ot * fl.TEMP_GRID).astype(np.int64)

    def ocv_at(self, soc: float, temp_c: float) -> float:
        """Open-circuit voltage (V), clamped at the grid edges."""
        return self._ocv.at(soc, temp_c)[0][0]

    def ocv_at_many(self, soc, temp_c) -> NDArray[np.float64]:
        """Vectorised `ocv_at`."""
        return self._ocv.at_many(soc, temp_c)[0][:, 0]

    def ocv_at_one_temp(self, soc, temp_c: float) -> NDArray[np.float64]:
        """`ocv_at_many` at an array of SOC and one temperature (one lookup of the temperature)."""
        return self._ocv.at_many_one_y(soc, temp_c)

    def docv_dt_at(self, soc: float) -> float:
        """Entropic coefficient dOCV/dT (V/K) at `soc`, linear in SOC, clamped."""
        axis, vals = self._docv_axis, self._docv
        if soc <= axis[0]:
            return vals[0]
        if soc >= axis[-1]:
            return vals[-1]
        i = bisect_right(axis, soc) - 1
        f = (soc - axis[i]) / (axis[i + 1] - axis[i])
        return vals[i] + f * (vals[i + 1] - vals[i])

    def docv_dt_at_many(self, soc) -> NDArray[np.float64]:
        """Vectorised `docv_dt_at` (numpy.interp clamps the same way)."""
        return np.interp(np.asarray(soc, dtype=float), self.ocv_soc_axis, self.docv_dt_v_per_k)

    def to_dict(self) -> dict[str, Any]:
        """The file representation (inverse of `from_dict`)."""
        d: dict[str, Any] = {"schema": SCHEMA, "name": self.name}
        d.update({k: float(getattr(self, k)) for k in SCALARS})
        d["grid"] = {
            "soc": self.soc_axis.tolist(),
            "temp_c": self.temp_axis_c.tolist(),
            "current_a": self.current_axis_a.tolist(),
        }
        d["current_dependence"] = self.current_dependence
        if self.tables:
            d["tables"] = {k: np.asarray(v).tolist() for k, v in self.tables.items()}
        if self.butler_volmer:
            d["butler_volmer"] = {k: np.asarray(v).tolist() for k, v in self.butler_volmer.items()}
        d["ocv"] = {
            "soc": self.ocv_soc_axis.tolist(),
            "temp_c": self.ocv_temp_axis_c.tolist(),
            "ocv_v": self.ocv_v.tolist(),
            "docv_dt_v_per_k": self.docv_dt_v_per_k.tolist(),
        }
        d.update(self.metadata)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any], origin: str = "cell parameters") -> CellParameters:
        """Build and validate from the file representation; errors name `origin` and the field."""
        return _from_dict(cls, d, origin)


# ---------------------------------------------------------------- parsing and validation

CURRENT_DEPENDENCES = ("table", "butler_volmer")
METADATA_KEYS = ("description", "sources", "provenance", "identification", "notes")
TOP_KEYS = (
    "schema", "name", *SCALARS, "grid", "current_dependence", "tables", "butler_volmer", "ocv",
    *METADATA_KEYS,
)  # fmt: skip
GRID_KEYS = ("soc", "temp_c", "current_a")
OCV_KEYS = ("soc", "temp_c", "ocv_v", "docv_dt_v_per_k")


def _from_dict(cls: type[CellParameters], d: dict[str, Any], origin: str) -> CellParameters:
    f = Fields(d, CellParameterError, origin)
    f.reject_unknown(TOP_KEYS)
    if d.get("schema") != SCHEMA:
        raise f.fail("schema", f"must be {SCHEMA!r}, got {d.get('schema')!r}")
    scalars = {k: f.number(k) for k in SCALARS}
    grid = f.section("grid")
    grid.reject_unknown(GRID_KEYS)
    mode = f.text("current_dependence", "table", choices=CURRENT_DEPENDENCES)
    tables: dict[str, NDArray[np.float64]] = {}
    if "tables" in d or mode == "table":
        t = f.section("tables")
        t.reject_unknown(RC_NAMES)
        tables = {k: t.array(k, 3) for k in RC_NAMES}
    bv: dict[str, NDArray[np.float64]] = {}
    if "butler_volmer" in d or mode == "butler_volmer":
        b = f.section("butler_volmer")
        b.reject_unknown(BV_NAMES)
        bv = {k: b.array(k, 2) for k in BV_NAMES}
    ocv = f.section("ocv")
    ocv.reject_unknown(OCV_KEYS)
    fields: dict[str, Any] = dict(
        name=str(d.get("name", "unnamed")),
        **scalars,
        soc_axis=grid.array("soc", 1),
        temp_axis_c=grid.array("temp_c", 1),
        current_axis_a=grid.array("current_a", 1),
        current_dependence=mode,
        tables=tables,
        butler_volmer=bv,
        ocv_soc_axis=ocv.array("soc", 1),
        ocv_temp_axis_c=ocv.array("temp_c", 1),
        ocv_v=ocv.array("ocv_v", 2),
        docv_dt_v_per_k=ocv.array("docv_dt_v_per_k", 1),
        metadata={k: d[k] for k in METADATA_KEYS if k in d},
    )
    try:
        return cls(**fields)
    except CellParameterError as exc:
        raise CellParameterError(f"{origin}: {exc}") from None


def _increasing(name: str, a: NDArray[np.float64]) -> None:
    if len(a) < 1:
        raise CellParameterError(f"{name}: axis is empty")
    if len(a) > 1 and not np.all(np.diff(a) > 0):
        raise CellParameterError(f"{name}: must be strictly increasing, got {a.tolist()}")


def _validate(p: CellParameters) -> None:
    for k in ("capacity_ah", "mass_kg", "specific_heat_j_per_kgk", "nominal_voltage_v"):
        if not getattr(p, k) > 0:
            raise CellParameterError(f"{k}: must be positive, got {getattr(p, k)}")
    if not 0 < p.voltage_min_v < p.voltage_max_v:
        raise CellParameterError(
            f"voltage_min_v, voltage_max_v: 0 < voltage_min_v < voltage_max_v required, got "
            f"{p.voltage_min_v} and {p.voltage_max_v}"
        )
    for name, axis in (
        ("grid.soc", p.soc_axis),
        ("grid.temp_c", p.temp_axis_c),
        ("grid.current_a", p.current_axis_a),
        ("ocv.soc", p.ocv_soc_axis),
        ("ocv.temp_c", p.ocv_temp_axis_c),
    ):
        _increasing(name, axis)
    if p.current_dependence not in CURRENT_DEPENDENCES:
        raise CellParameterError(
            f"current_dependence: must be one of {', '.join(CURRENT_DEPENDENCES)}, "
            f"got {p.current_dependence!r}"
        )
    shape3 = (len(p.soc_axis), len(p.temp_axis_c), len(p.current_axis_a))
    for k, v in p.tables.items():
        _check_table(f"tables.{k}", v, shape3)
    for k, v in p.butler_volmer.items():
        _check_table(f"butler_volmer.{k}", v, shape3[:2], allow_zero=k.endswith("ct_ohm"))
    n_soc, n_t = len(p.ocv_soc_axis), len(p.ocv_temp_axis_c)
    if p.ocv_v.shape != (n_soc, n_t):
        raise CellParameterError(f"ocv.ocv_v: must have shape {(n_soc, n_t)}, got {p.ocv_v.shape}")
    if p.docv_dt_v_per_k.shape != (n_soc,):
        raise CellParameterError(
            f"ocv.docv_dt_v_per_k: must have shape {(n_soc,)}, got {p.docv_dt_v_per_k.shape}"
        )
    if np.any(p.ocv_v <= 0):
        raise CellParameterError("ocv.ocv_v: must be positive")
    unknown = [k for k in p.metadata if k not in METADATA_KEYS]
    if unknown:
        raise CellParameterError(
            f"{unknown[0]}: unknown metadata key (known: {', '.join(METADATA_KEYS)})"
        )


def _check_table(name: str, v: NDArray[np.float64], shape: tuple, allow_zero: bool = False) -> None:
    if v.shape != shape:
        raise CellParameterError(f"{name}: must have shape {shape}, got {v.shape}")
    bad = v < 0 if allow_zero else v <= 0
    if np.any(bad):
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise CellParameterError(
            f"{name}: must be {'non-negative' if allow_zero else 'positive'}, "
            f"got {v[idx]} at index {list(idx)}"
        )
