"""What a new user gets wrong gets one line naming the option or file, exit 2."""

from __future__ import annotations

import pytest
import yaml

from packtherm.deploy import bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.models.cell.params import METADATA_KEYS
from packtherm.service.cli import main

CELL = bundled("cells/lfp-20ah.yaml")
DRIVE = bundled("logs/bus-route-aggressive-25c.drive.csv")


def _one_line(capsys, argv) -> str:
    rc = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


@pytest.fixture
def typo_cell(tmp_path):
    """The bundled cell with `current_dependence:` misspelt, as a user would."""
    text = CELL.read_text()
    assert "\ncurrent_dependence: butler_volmer\n" in text
    path = tmp_path / "typo.yaml"
    path.write_text(text.replace("\ncurrent_dependence:", "\ncurrent_dependance:"))
    return path


@pytest.mark.parametrize(
    "argv",
    [
        ["cell", "{cell}"],
        ["validate", DRIVE, "--cell", "{cell}", "--out", "{tmp}/v"],
        ["simulate", "--cycle", "nedc", "--cell", "{cell}", "--out", "{tmp}/s"],
        ["estimate", DRIVE, "--cell", "{cell}", "--no-plot", "--out", "{tmp}/e"],
    ],
    ids=lambda a: a[0],
)
def test_a_typo_in_an_optional_cell_key_is_rejected_with_the_known_keys(
    capsys, tmp_path, typo_cell, argv
):
    """Not 'valid' in table mode: the misspelt key must not silently change the model."""
    args = [str(a).format(cell=typo_cell, tmp=tmp_path) for a in argv]
    err = _one_line(capsys, args)
    assert f"{typo_cell}: current_dependance: unknown key (known: " in err
    assert "current_dependence" in err and "provenance" in err  # lists the known keys
    assert "--pack" not in err and "--cooling" not in err  # blames the file, not an option


@pytest.mark.parametrize(
    ("section", "key"),
    [("grid", "temp_cc"), ("ocv", "ocv_volt"), ("butler_volmer", "r0_inf"), (None, "Capacity_ah")],
)
def test_unknown_keys_at_any_level_name_their_dotted_path(tmp_path, section, key):
    doc = yaml.safe_load(CELL.read_text())
    (doc if section is None else doc[section])[key] = 1.0
    path = tmp_path / "cell.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match="unknown key") as exc:
        load_cell_parameters(path)
    where = key if section is None else f"{section}.{key}"
    assert f"{path}: {where}: unknown key (known: " in str(exc.value)


def test_free_form_notes_live_under_the_metadata_keys(tmp_path):
    doc = yaml.safe_load(CELL.read_text())
    doc["notes"] = "measured on rig 2; see the lab book"
    doc["provenance"] = {"lab": "somewhere", "anything": [1, 2, 3]}
    path = tmp_path / "cell.yaml"
    path.write_text(yaml.safe_dump(doc))
    cell = load_cell_parameters(path)
    assert cell.metadata["notes"].startswith("measured") and "notes" in METADATA_KEYS
    assert cell.current_dependence == "butler_volmer"


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--pack", "160x20"], "--pack: pack layout must look like '160S20P', got '160x20'"),
        (["--cooling", "-1"], "--cooling: must be >= 0 W/K and finite, got -1"),
        (["--cooling", "nan"], "--cooling: must be >= 0 W/K and finite, got nan"),
        (["--cell", "{tmp}/missing.yaml"], "missing.yaml: cannot read"),
    ],
)
def test_validate_names_the_option_or_file_each_error_came_from(capsys, tmp_path, argv, needle):
    args = ["validate", DRIVE, "--out", tmp_path / "v", *(a.format(tmp=tmp_path) for a in argv)]
    err = _one_line(capsys, args)
    assert needle.format(tmp=tmp_path) in err
    if "--cell" in argv:
        assert "--pack" not in err and "--cooling" not in err
