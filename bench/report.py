"""What the reliability benches (bench_soak, bench_bus_load, bench_fuzz, bench_faults,
bench_subscribers) share: the machine's note, the JSON written, the table printed, the
exit status (0 when every check passed)."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

Row = tuple[str, str, str]  # what, the figure, a note
RESULTS = Path(__file__).resolve().parent / "results"


def arguments(doc: str, name: str) -> argparse.ArgumentParser:
    """A bench's command line: its docstring's first line, `--out` (bench/results/`name`)."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--out", type=Path, default=RESULTS / name)
    return ap


def machine() -> dict:
    return {"cpus": os.cpu_count(), "load_1min": os.getloadavg()[0]}


def report(results: dict, rows: list[Row], out: Path) -> int:
    """`results` (with its `pass` checks) as JSON at `out`, `rows` as a table on stdout."""
    results = {**results, "machine": machine()}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + "\n")
    width = max(len(r[0]) for r in rows)
    vwidth = max(len(r[1]) for r in rows)
    for name, value, note in rows:
        print(f"{name:<{width}}  {value:>{vwidth}}  {note}".rstrip())
    failed = [k for k, ok in results["pass"].items() if not ok]
    print(f"wrote {out}" + (f"; FAILED: {', '.join(failed)}" if failed else "; every check passed"))
    return 1 if failed else 0
