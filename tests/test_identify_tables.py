"""Per-pulse values onto the parameter grid: a branch that vanished must not steer its C."""

from __future__ import annotations

import dataclasses

import numpy as np

from packtherm.models.identification.level_types import PulseFit
from packtherm.models.identification.rc_tables import GridAxes, order_branches, rc_tables

R0, R1, C1, R2, C2 = 4e-3, 1e-4, 5e4, 2e-4, 1e6


def _pulse(soc: float, temp_c: float, current_a: float, r1: float = R1, c1: float = C1):
    return PulseFit(
        index=0, current_a=current_a, soc=soc, soc_r0=soc, temp_c=temp_c, temp_r0_c=temp_c,
        r0_ohm=R0, r0_start_ohm=R0, r0_end_ohm=R0, r1_ohm=r1, c1_f=c1, tau1_s=r1 * c1,
        r2_ohm=R2, c2_f=C2, tau2_s=R2 * C2,
    )  # fmt: skip


def _axes(extra: list[PulseFit]) -> GridAxes:
    pulses = [
        _pulse(soc + d, temp + 0.1, cur)
        for soc in (0.5, 0.7, 0.9)
        for temp in (15.0, 25.0)
        for cur in (10.0, -10.0)
        for d in (-0.004, 0.0)
    ]
    return GridAxes(
        soc=np.array([0.5, 0.7, 0.9]),
        temp_c=np.array([15.0, 25.0]),
        current_a=np.array([10.0]),
        pulses=[(None, p) for p in pulses + extra],
    )


def test_a_pulse_whose_fast_branch_vanished_keeps_its_r1_but_not_its_c1():
    # R1 at the level fit's lower bound: tau1 / R1 is 1e8 F, which in the least squares
    # dragged C1 to its lower bound at other nodes (tau1 0.1 s on packtherm's own protocol)
    gone = _pulse(0.9, 15.1, 10.0, r1=1e-7, c1=1.1e8)
    assert gone.fast_branch_vanished and not _pulse(0.9, 15.1, 10.0).fast_branch_vanished
    tables, _ = rc_tables(_axes([gone]))
    np.testing.assert_allclose(tables["c1_f"], C1, rtol=1e-6)
    np.testing.assert_allclose(tables["c2_f"], C2, rtol=1e-6)
    # the vanished branch is a measurement of R1 (near zero there): it still counts
    assert tables["r1_ohm"][2, 0, 0] < 0.95 * R1
    np.testing.assert_allclose(tables["r1_ohm"][:2, :, 0], R1, rtol=0.01)


def test_without_a_vanished_branch_the_tables_reproduce_the_pulses():
    tables, filled = rc_tables(_axes([]))
    for key, value in (("r0_ohm", R0), ("r1_ohm", R1), ("c1_f", C1), ("r2_ohm", R2), ("c2_f", C2)):
        np.testing.assert_allclose(tables[key], value, rtol=1e-6, err_msg=key)
    assert filled == []


def test_the_branches_are_ordered_fast_then_slow_at_every_node_and_each_node_keeps_its_pair():
    rng = np.random.default_rng(1)
    shape = (3, 2, 4)
    tables = {
        "r0_ohm": np.full(shape, R0),
        "r1_ohm": rng.uniform(1e-5, 3e-4, shape),
        "c1_f": rng.uniform(1e3, 1e5, shape),
        "r2_ohm": rng.uniform(1e-5, 3e-4, shape),
        "c2_f": rng.uniform(1e4, 1e6, shape),
    }
    tables["r1_ohm"][1, 0], tables["c1_f"][1, 0] = 2e-4, 2e5  # tau1 40 s against ...
    tables["r2_ohm"][1, 0], tables["c2_f"][1, 0] = 1e-5, 1e5  # ... tau2 1 s: crossed
    before = {k: v.copy() for k, v in tables.items()}
    mean_tau = lambda r, c: np.mean(tables[r] * tables[c], axis=2)  # noqa: E731
    crossed = mean_tau("r1_ohm", "c1_f") > mean_tau("r2_ohm", "c2_f")
    assert crossed[1, 0]
    axes = GridAxes(np.array([0.5, 0.7, 0.9]), np.array([15.0, 25.0]), np.ones(4), [])
    swapped = order_branches(tables, axes)
    assert len(swapped) == crossed.sum()
    assert {(n["soc"], n["temp_c"]) for n in swapped} >= {(0.7, 15.0)}
    assert np.all(mean_tau("r1_ohm", "c1_f") <= mean_tau("r2_ohm", "c2_f"))
    for k, other in (
        ("r1_ohm", "r2_ohm"),
        ("c1_f", "c2_f"),
        ("r2_ohm", "r1_ohm"),
        ("c2_f", "c1_f"),
    ):
        np.testing.assert_array_equal(tables[k][crossed], before[other][crossed])
        np.testing.assert_array_equal(tables[k][~crossed], before[k][~crossed])
    np.testing.assert_array_equal(tables["r0_ohm"], before["r0_ohm"])
    assert order_branches(tables, axes) == []  # ordered stays ordered


def test_a_node_seen_only_from_far_away_is_filled_not_fitted():
    """A level whose pulses all failed leaves its node with only the neighbours' pulses
    drifting towards it (hat weights ~0.17 each). Fitted, that node takes any value that
    helps the neighbours' residuals (long-pulses' SOC 0.1, 35 C, 80 A node sat at the
    bound, 0.25 mOhm against 2.36 at 40 A); it is filled from its neighbours instead."""
    from packtherm.models.identification.grid import fit_grid

    soc_axis, temp_axis = np.array([0.1, 0.2, 0.3]), np.array([25.0])
    soc = np.array([0.183, 0.183, 0.2, 0.3, 0.3])  # two pulses drifted down from 0.2
    r = np.array([2.3e-3, 2.1e-3, 2.0e-3, 1.8e-3, 1.8e-3])  # noisy: they disagree
    grid, filled = fit_grid(soc_axis, temp_axis, soc, np.full(5, 25.0), r)
    assert filled[0, 0] and not filled[1:, 0].any()
    assert grid[0, 0] == grid[1, 0]  # the end node takes its neighbour's value (clamped)
    assert 1.5e-3 < grid[0, 0] < 3e-3


def test_a_pulse_whose_rc_fit_failed_still_measures_r0():
    """R0 comes from a pulse's voltage steps, not from its RC fit: a 4C pulse of 30 s that
    no 2-RC shape follows fails its fit, yet its edges measured R0. Filling that node from
    the other currents instead missed it (long-pulses, 15 C, SOC 0.88, 80 A: 2.34 mOhm
    filled against 2.18 measured, 13 mV on the bus drive at 90 A)."""
    low_r0 = 0.5 * R0
    failed = [
        dataclasses.replace(
            _pulse(soc, 15.1, 80.0, r1=9.0, c1=1.0),
            r0_ohm=low_r0,
            r0_start_ohm=1.5 * low_r0,
            r0_end_ohm=0.5 * low_r0,
            r2_ohm=9.0,
            problems=["R^2 0.99 below 0.999"],
        )
        for soc in (0.5, 0.7)
    ]
    fine = [_pulse(0.9, 15.1, 80.0)] + [_pulse(s, 25.1, 80.0) for s in (0.5, 0.7, 0.9)]
    axes = _axes(failed + fine)
    axes = GridAxes(axes.soc, axes.temp_c, np.array([10.0, 80.0]), axes.pulses)
    tables, filled = rc_tables(axes)
    # the failed pulses' R0 sets their nodes (15 C, 80 A, SOC 0.5 and 0.7) ...
    # (at 15.1 C, 1 % of each pulse's weight falls on the 25 C node)
    np.testing.assert_allclose(tables["r0_ohm"][:2, 0, 1], low_r0, rtol=0.02)
    np.testing.assert_allclose(tables["r0_ohm"][2, :, 1], R0, rtol=0.02)
    assert not any(n["parameter"] == "r0_ohm" for n in filled)
    # ... their RC values (9 ohm) do not: those nodes are filled from SOC 0.9
    np.testing.assert_allclose(tables["r1_ohm"][:2, 0, 1], R1, rtol=1e-6)
    assert {(n["parameter"], n["soc"]) for n in filled if n["current_a"] == 80.0} == {
        (k, s) for k in ("r1_ohm", "c1_f", "r2_ohm", "c2_f") for s in (0.5, 0.7)
    }
    # the end edges alone (the SOC-step fill's R0): only R0 differs
    ends, _ = rc_tables(axes, r0_edge="end")
    np.testing.assert_allclose(ends["r0_ohm"][:2, 0, 1], 0.5 * low_r0, rtol=0.05)
    for key in ("r1_ohm", "c1_f", "r2_ohm", "c2_f"):
        np.testing.assert_array_equal(ends[key], tables[key])


def test_the_soc_step_fill_sees_the_end_edge_r0_and_nothing_else_changes():
    """A SOC step's minutes of current see the surface after current has flowed, as a
    pulse's end edge does: the provisional TECM that removes its overpotential takes R0
    from the end edges (coarse-steps, 15 C, SOC 0.9: the mean of both edges put the OCV
    2.7 mV high, the end edge 1.5 mV), with R0's Butler-Volmer terms refitted to it."""
    from packtherm.models.identification.identify import _rc_result, _with_end_edge_r0

    pulses = [
        dataclasses.replace(_pulse(s, t, i), r0_start_ohm=(1.0 + 0.1 / i) * R0,
                            r0_end_ohm=(1.0 - 0.1 / i) * R0, r0_ohm=R0 * (1.0 + 1.0 / i))
        for s in (0.5, 0.7, 0.9) for t in (15.1, 25.1) for i in (10.0, 20.0, 40.0)
    ]  # fmt: skip
    axes = GridAxes(np.array([0.5, 0.7, 0.9]), np.array([15.0, 25.0]),
                    np.array([10.0, 20.0, 40.0]), [(None, p) for p in pulses])  # fmt: skip
    rc, _ = _rc_result(axes, "butler_volmer")
    end = _with_end_edge_r0(axes, rc, "butler_volmer")
    np.testing.assert_allclose(end.tables["r0_ohm"], rc_tables(axes, "end")[0]["r0_ohm"])
    np.testing.assert_allclose(end.tables["r0_ohm"][0, 0], R0 * (1 - 0.1 / axes.current_a),
                               rtol=0.01)  # fmt: skip
    assert rc.tables["r0_ohm"][0, 0, 0] > 1.09 * R0  # the mean table is another one
    for key in ("r1_ohm", "c1_f", "r2_ohm", "c2_f"):
        assert end.tables[key] is rc.tables[key]
    for key, value in end.butler_volmer.items():
        if key.startswith("r0_"):  # refitted: the end edges fall with current, less
            assert not np.allclose(value, rc.butler_volmer[key]), key
        else:
            assert value is rc.butler_volmer[key], key
