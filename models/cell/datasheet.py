"""The datasheet scalars of the paper's Table 1 cell: the one place they are written.

The paper's cell is a 20 Ah prismatic LiFePO4 cell (Table 1). The physics reference, the
literature parameter generator and the tests all describe this cell, so they read its
capacity, voltage limits, mass, heat capacity and size from `TABLE1_CELL`.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CellDatasheet:
    """What a cell's datasheet states (SI units, the unit in each name)."""

    chemistry: str
    capacity_ah: float
    nominal_voltage_v: float
    voltage_min_v: float
    voltage_max_v: float
    mass_kg: float
    specific_heat_j_per_kgk: float
    size_m: tuple[float, float, float]  # length x thickness x height

    def cell_scalars(self) -> dict[str, float]:
        """The scalars a `CellParameters` takes from a datasheet, by its field names."""
        return {
            "capacity_ah": self.capacity_ah,
            "nominal_voltage_v": self.nominal_voltage_v,
            "voltage_min_v": self.voltage_min_v,
            "voltage_max_v": self.voltage_max_v,
            "mass_kg": self.mass_kg,
            "specific_heat_j_per_kgk": self.specific_heat_j_per_kgk,
        }

    @property
    def thermal_mass_j_per_k(self) -> float:
        """m c of one cell."""
        return self.mass_kg * self.specific_heat_j_per_kgk

    @property
    def volume_m3(self) -> float:
        a, b, c = self.size_m
        return a * b * c

    @property
    def surface_m2(self) -> float:
        a, b, c = self.size_m
        return 2.0 * (a * b + a * c + b * c)


# Paper Table 1: LiFePO4, 3.2 V, 20 Ah, 2.50-3.65 V, 654 g, 148 x 27 x 98 mm, 1060 J/(kg K).
TABLE1_CELL = CellDatasheet(
    chemistry="LiFePO4",
    capacity_ah=20.0,
    nominal_voltage_v=3.2,
    voltage_min_v=2.5,
    voltage_max_v=3.65,
    mass_kg=0.654,
    specific_heat_j_per_kgk=1060.0,
    size_m=(0.148, 0.027, 0.098),
)
