"""Package discovery for the `packtherm` distribution (metadata lives in pyproject.toml).

The repository's source folders install as subpackages of `packtherm`, so no generic
top-level name (`models`, `service`) lands in site-packages: `models/` is
`packtherm.models`, and every folder below it (with or without `__init__.py`) is found
here, so a new subpackage cannot be left out of a wheel by forgetting a list.
"""

from __future__ import annotations

from setuptools import find_namespace_packages, setup

SOURCE_FOLDERS = {
    "packtherm.models": "models",
    "packtherm.drivers": "drivers",
    "packtherm.service": "service",
}
DATA_PACKAGE = {"packtherm.deploy": "deploy"}  # bundled files only, see package-data


def discover() -> list[str]:
    """Every package under the mapped source folders, by its installed name."""
    packages = []
    for name, folder in SOURCE_FOLDERS.items():
        packages.append(name)
        found = find_namespace_packages(where=folder, exclude=["*__pycache__*"])
        packages += [f"{name}.{sub}" for sub in found]
    return [*packages, *DATA_PACKAGE]


setup(packages=discover(), package_dir={**SOURCE_FOLDERS, **DATA_PACKAGE})
