"""Package layout: discovery finds every source folder, and no generic name is installed."""

from __future__ import annotations

import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _setup_module():
    spec = importlib.util.spec_from_file_location("packtherm_setup", REPO / "setup.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    import setuptools

    real_setup, setuptools.setup = setuptools.setup, lambda **kw: kw
    try:
        spec.loader.exec_module(module)
    finally:
        setuptools.setup = real_setup
    return module


def test_every_folder_with_python_code_is_a_discovered_package():
    setup = _setup_module()
    packages = set(setup.discover())
    for name, folder in setup.SOURCE_FOLDERS.items():
        for directory in {p.parent for p in (REPO / folder).rglob("*.py")}:
            rel = directory.relative_to(REPO / folder)
            expected = ".".join([name, *rel.parts]) if rel.parts else name
            assert expected in packages, f"{directory} would be left out of the wheel"
    assert all(p.startswith("packtherm.") for p in packages)  # nothing generic at top level
    assert not any("__pycache__" in p for p in packages)
