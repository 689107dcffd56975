"""A command whose optional dependency is missing, outside the supported range, or has an
API packtherm does not speak says so in one line naming the package and its version."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from packaging.specifiers import SpecifierSet

from packtherm.service import extras
from packtherm.service.cli import main

PYPROJECT = (Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()


def _one_line(capsys, argv: list[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_the_declared_ranges_are_pyprojects():
    (pybamm,) = re.findall(r'"pybamm([^"]+)"', PYPROJECT)
    assert extras.declared_range("pybamm") == str(SpecifierSet(pybamm))
    assert extras.declared_range("torch") == "==2.13.0"


@pytest.mark.parametrize(
    ("argv", "package", "extra"),
    [
        (["reference", "sanity"], "pybamm", "reference"),
        (["train", "x.csv", "--out", "m.npz"], "torch", "train"),
    ],
)
def test_a_missing_extra_is_one_line_naming_it(monkeypatch, capsys, argv, package, extra):
    monkeypatch.setattr(extras, "installed_version", lambda name: None)
    err = _one_line(capsys, argv)
    assert f"needs {package}, which is not installed" in err and f"packtherm[{extra}]" in err


def test_a_version_outside_the_range_is_named(monkeypatch, capsys):
    monkeypatch.setattr(extras, "installed_version", lambda name: "27.0.1")
    err = _one_line(capsys, ["reference", "sanity"])
    assert "pybamm 27.0.1 is installed; packtherm supports pybamm" in err
    assert extras.declared_range("pybamm") in err


@pytest.mark.physics
def test_an_api_that_changed_is_named_with_its_version_not_a_traceback(monkeypatch, capsys):
    """The failure a fresh machine met with PyBaMM 26.12: the old keyword, reproduced."""
    pybamm = pytest.importorskip("pybamm", reason="the 'reference' extra is not installed")
    from packtherm.models.reference import parameters

    def old_call(pv, values, *, new_keys):
        pv.update(dict(values), check_already_exists=not new_keys)

    monkeypatch.setattr(parameters, "update_parameters", old_call)
    if "check_already_exists" in str(pybamm.ParameterValues.update.__code__.co_varnames):
        pytest.skip(f"PyBaMM {pybamm.__version__} still takes check_already_exists")
    err = _one_line(capsys, ["reference", "sanity"])
    assert f"pybamm {pybamm.__version__}: its API does not fit packtherm" in err
    assert "check_already_exists" in err


def test_an_error_of_the_commands_own_passes_through(monkeypatch):
    with pytest.raises(ZeroDivisionError), extras.api_guard(["pybamm"]):
        raise ZeroDivisionError  # not an API error
    with pytest.raises(TypeError), extras.api_guard(["pybamm"]):
        len(5)  # raised here, in neither PyBaMM nor its adapters
