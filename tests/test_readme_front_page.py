"""The README is a front page: short, its two commands first, and what it quotes of the
demo is what the demo prints."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
MAX_LINES = 300
# what changes between runs: the replay's pace, the Zenoh port, the wall time, the plot's path
VOLATILE = (
    (re.compile(r" at \d+(\.\d+)?x on "), " at Nx on "),
    (re.compile(r"tcp/127\.0\.0\.1:\d+"), "tcp/127.0.0.1:PORT"),
    (re.compile(r"^ticks (\d+) in \d+ s;"), r"ticks \1 in N s;"),
    (re.compile(r"^plot: .*demo\.png$"), "plot: DIR/demo.png"),
)


def _masked(lines: list[str]) -> list[str]:
    out = []
    for line in lines:
        for pattern, repl in VOLATILE:
            line = pattern.sub(repl, line)
        out.append(line.rstrip())
    return out


def _quoted_demo() -> list[str]:
    block = README.split("<!-- demo:start -->", 1)[1].split("<!-- demo:end -->", 1)[0]
    lines = block.strip().splitlines()
    assert lines[0].startswith("```") and lines[-1] == "```", "the demo quote is a code block"
    return lines[1:-1]


def test_the_readme_is_a_front_page():
    assert README.count("\n") <= MAX_LINES
    first_screen = README[: README.index("## Run the onboard service")]
    assert "make demo   # the main job" in first_screen and "make test   # the test" in first_screen
    assert "packtherm run --config" in README[: len(README) // 2]  # the service by hand, early


@pytest.mark.slow
def test_the_readme_quotes_what_the_demo_prints(tmp_path):
    """`make demo` runs at 25x; at 100x it prints the same lines (the subscriber still gets
    every forecast), only the pace and the wall time differ, and those are masked."""
    env = {**os.environ, "TZ": "UTC"}  # the listen view's clock column is local time
    proc = subprocess.run(
        [sys.executable, "-m", "packtherm.service.cli", "demo", "--speed", "100",
         "--out", str(tmp_path / "demo")],
        capture_output=True, text=True, timeout=300, env=env,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    printed = _masked(proc.stdout.splitlines())
    quoted = _masked(_quoted_demo())
    assert quoted == printed, "README's demo block should be:\n" + "\n".join(
        proc.stdout.splitlines()
    )
    assert (tmp_path / "demo" / "demo.png").is_file()
