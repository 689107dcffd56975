"""Plots speak one unit style and their labels can be read."""

from __future__ import annotations

import re

import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.text import Text
from test_styles_cli import _drive, _write_with_districts

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.models.cell.params import RC_NAMES
from packtherm.models.style.features import FEATURE_NAMES
from packtherm.models.style.pca import principal_components
from packtherm.service.cli import main
from packtherm.service.commands import identify
from packtherm.service.offline import style_report
from packtherm.service.offline.style_table import read_feature_table

matplotlib.use("Agg")
# a temperature unit other than °C: "degC", "deg C", "(C)", "25 C"
NOT_DEGREES_C = re.compile(r"deg ?C\b|\(C\)|\d C\b")


def _texts(fig: Figure) -> list[str]:
    return [t.get_text() for t in fig.findobj(Text) if t.get_text()]


@pytest.fixture
def saved_figures(monkeypatch):
    """Every figure any command saves, with its file name."""
    saved: list[tuple[str, Figure]] = []
    original = Figure.savefig

    def spy(self, fname, *args, **kwargs):
        saved.append((str(fname), self))
        return original(self, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", spy)
    return saved


def test_every_plot_writes_temperatures_in_degrees_c(tmp_path, saved_figures, capsys):
    sim = tmp_path / "sim"
    drives = []
    for k, accel in enumerate((0.6, 1.0, 1.4, 1.8)):
        path = tmp_path / f"{k}.csv"
        _write_with_districts(path, _drive(accel, seed=k))
        drives.append(str(path))
    decoded = tmp_path / "samples.csv"
    runs = [
        ["simulate", "--cycle", "nedc", "--out", sim],
        ["decode", sim / "can.log", "--config", bundled("config/default.yaml"), "--out", decoded],
        ["validate", sim / "drive.csv", decoded, "--out", tmp_path / "val"],
        ["estimate", sim / "drive.csv", "--out", tmp_path / "est"],
        ["styles", *drives, "--segments", "district", "--out", tmp_path / "st"],
    ]
    for argv in runs:
        assert main([str(a) for a in argv]) == 0, argv
    cell = load_cell_parameters(bundled("cells/lfp-20ah.yaml"))
    import matplotlib.pyplot as plt

    report = {"ocv": {"rested": {}, "filled_from_soc_steps": {}, "ocv_tests": {}, "docv_dt": "x"}}
    identify._ocv_plot(plt, cell, report, tmp_path / "ocv.png")
    identify._surface_plot(plt, cell, [], RC_NAMES[0], tmp_path / "r0.png")
    names = {p.rsplit("/", 1)[-1] for p, _ in saved_figures}
    assert {"drive.png", "estimate.png", "samples.png", "biplot.png", "ocv.png"} <= names
    for path, fig in saved_figures:
        texts = _texts(fig)
        bad = [t for t in texts if NOT_DEGREES_C.search(t)]
        assert bad == [], (path, bad)
    temperature_plots = [p for p, f in saved_figures if any("°C" in t for t in _texts(f))]
    assert len(temperature_plots) >= 5  # drive, two validations, estimate, identification
    capsys.readouterr()


def _overlapping(fig: Figure, texts: list[Text]) -> list[tuple[str, str]]:
    renderer = fig.canvas.get_renderer()
    boxes = [(t.get_text(), t.get_window_extent(renderer)) for t in texts]
    return [
        (a, b)
        for i, (a, box_a) in enumerate(boxes)
        for b, box_b in boxes[i + 1 :]
        if box_a.overlaps(box_b)
    ]


@pytest.mark.parametrize("source", ["paper table", "simulated drivers"])
def test_biplot_labels_do_not_overlap_and_the_legends_say_what_they_show(source, tmp_path):
    if source == "paper table":
        table = read_feature_table(bundled("examples/paper-driver-table.csv"))
    else:
        table = read_feature_table(_simulated_features(tmp_path))
    result = principal_components(table.values, FEATURE_NAMES)
    fig = style_report.biplot_figure(table, result)
    fig.canvas.draw()
    axes_texts = [t for t in fig.axes[0].texts if t.get_text()]
    assert len(axes_texts) == len(FEATURE_NAMES)  # one label per variable, none per point
    assert _overlapping(fig, axes_texts) == []
    titles = [lg.get_title().get_text() for lg in fig.legends]
    assert titles == ["driver (colour)", "district (marker)"]
    entries = [[t.get_text() for t in lg.get_texts()] for lg in fig.legends]
    assert entries[0] == list(dict.fromkeys(table.drivers))
    assert entries[1] == list(dict.fromkeys(table.districts))
    assert not any("text =" in t for t in _texts(fig))


def _simulated_features(tmp_path):
    drives = []
    for k, accel in enumerate((0.6, 1.0, 1.4, 1.8)):
        path = tmp_path / f"{'ABCD'[k]}.csv"
        _write_with_districts(path, _drive(accel, seed=k))
        drives.append(str(path))
    assert main(["styles", *drives, "--segments", "district", "--out", str(tmp_path / "s")]) == 0
    return tmp_path / "s" / "features.csv"


def test_the_spreading_separates_labels_placed_on_top_of_each_other():
    fig = Figure(figsize=(4, 4))
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    texts = [ax.text(0.5, 0.1 + 0.01 * k, f"label {k}", ha="center") for k in range(4)]
    fig.canvas.draw()
    assert _overlapping(fig, texts)
    style_report._spread_labels(fig, ax, texts)
    assert _overlapping(fig, texts) == []
    assert np.all([abs(t.get_position()[0] - 0.5) < 0.5 for t in texts])


def test_validate_says_when_the_logged_temperature_is_quantised(tmp_path, saved_figures, capsys):
    """The bundled DBC carries the cell temperature in 0.5 °C steps: decoded samples are
    quantised and the plot says that most of the temperature error is that rounding."""
    decoded = tmp_path / "samples.csv"
    log = bundled("logs/bus-route-aggressive-25c.log.gz")
    assert main(["decode", str(log), "--config", str(bundled("config/default.yaml")),
                 "--out", str(decoded)]) == 0  # fmt: skip
    drive = bundled("logs/bus-route-aggressive-25c.drive.csv")  # unquantised: no note
    assert main(["validate", str(decoded), str(drive), "--out", str(tmp_path / "v")]) == 0
    by_name = {p.rsplit("/", 1)[-1]: f for p, f in saved_figures}
    note = "the logged temperature's resolution is 0.5 °C"
    assert any(note in t for t in _texts(by_name["samples.png"]))
    assert not any("resolution" in t for t in _texts(by_name["bus-route-aggressive-25c.drive.png"]))
    import json

    files = json.loads((tmp_path / "v" / "report.json").read_text())["files"]
    assert [f["temp_resolution_k"] for f in files] == [0.5, None]
    capsys.readouterr()
