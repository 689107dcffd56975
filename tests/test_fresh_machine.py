"""What a new user meets on a fresh clone: per-target installs, PATH, the VM tests' packages,
the README's install notes."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
from vcan_vm import load_runner, unavailable_message

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
MAKEFILE = (ROOT / "Makefile").read_text()


def _fresh_machine_section() -> str:
    start = README.index("## On a fresh machine")
    return README[start : README.index("\n## ", start + 1)]


def _install_deps_packages() -> tuple[str, ...]:
    script = (ROOT / "tools" / "vcan-vm" / "install-deps.sh").read_text()
    (listed,) = re.findall(r"^packages=\(([^)]*)\)", script, re.M)
    return tuple(listed.split())


def _recipe(target: str) -> tuple[str, list[str]]:
    """A Makefile target's prerequisites and recipe lines."""
    match = re.search(rf"^{re.escape(target)}:([^\n]*)\n((?:\t[^\n]*\n)*)", MAKEFILE, re.M)
    assert match, target
    return match.group(1), [line.strip() for line in match.group(2).splitlines()]


def test_each_make_target_installs_only_what_it_needs():
    prereq, _ = _recipe("demo")
    assert ".installed-base" in prereq
    _, base = _recipe("$(VENV)/.installed-base")
    assert any(line.endswith("pip install --quiet -e .") for line in base), base  # no extras
    for target in ("test", "test-fast"):
        prereq, _ = _recipe(target)
        assert ".installed-test" in prereq, target
    _, test = _recipe("$(VENV)/.installed-test")
    assert any('-e ".[dev,reference,train,mf4]"' in line for line in test), test
    assert "train" not in "".join(base)  # the demo needs no torch


def test_the_fresh_machine_section_says_path_sizes_times_and_how_to_get_the_full_suite():
    section = _fresh_machine_section()
    assert ". .venv/bin/activate" in section.replace("\n", " ") and ".venv/bin/" in section
    assert section.index("not on your PATH") < section.index("| target |")  # said at the top
    for target in ("make demo", "make test", "make test-fast", "make vm-deps", "make wheel-check"):
        row = next(line for line in section.splitlines() if line.startswith(f"| `{target}`"))
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert len(cells) == 4 and all(cells), row  # installs, disk, time
    assert "TEST_FAST_TIME" not in section
    for package in _install_deps_packages():
        assert package in section, package
    assert "sudo make vm-deps && make test" in section


def test_the_vm_skip_reason_names_every_package_and_make_vm_deps(monkeypatch):
    runner = load_runner()
    assert _install_deps_packages() == runner.DEBIAN_PACKAGES
    message = unavailable_message(runner, "qemu-system-x86_64 is not installed")
    for package in runner.DEBIAN_PACKAGES:
        assert package in message, package
    assert "make vm-deps" in message and "\n" not in message


@pytest.mark.parametrize("tool", ["candump", "canplayer"])
def test_missing_can_utils_is_a_reason_to_skip(monkeypatch, tool):
    """The guest runs the host's can-utils: without them the VM tests skip, not fail."""
    runner = load_runner()
    real_which = shutil.which
    monkeypatch.setattr(runner, "find_kernel", lambda: Path("/boot/vmlinuz-x"))
    monkeypatch.setattr(runner, "_is_static_elf", lambda path: True)
    monkeypatch.setattr(type(runner.BUSYBOX), "is_file", lambda self: True)
    monkeypatch.setattr(
        runner.shutil, "which", lambda name: None if name == tool else real_which("sh")
    )
    reason = runner.unavailable_reason()
    assert reason is not None and tool in reason and "can-utils" in reason


def test_the_readme_says_how_to_read_mf4_and_the_extra_exists():
    pyproject = (ROOT / "pyproject.toml").read_text()
    assert re.search(r'^mf4 = \["python-can\[mf4\]', pyproject, re.M)
    assert 'pip install ".[mf4]"' in README and "packtherm[mf4]" in README


def test_the_readme_gives_the_columns_of_both_csv_formats():
    from packtherm.drivers.csv_log import DRIVE_COLUMNS, DRIVE_TEXT_COLUMNS
    from packtherm.models.protocols.hppc_log import HPPC_COLUMNS

    start = README.index("### CSV formats")
    section = README[start : README.index("\n### ", start + 1)]
    drive, hppc = section.split("**HPPC log**")
    for column in (*DRIVE_COLUMNS, *DRIVE_TEXT_COLUMNS):
        assert f"| `{column}` |" in drive, column
    for column in HPPC_COLUMNS:
        assert f"| `{column}` |" in hppc, column
    assert "discharge current positive" in section.replace("**", "")
