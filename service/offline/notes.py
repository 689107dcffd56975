"""What a command tells its user besides its results: one warning line on stderr."""

from __future__ import annotations

import sys

from packtherm.models.cell.excursions import GridExcursions


def warn(command: str, text: str) -> None:
    """`packtherm COMMAND: warning: TEXT`, one line on stderr (after what stdout has)."""
    sys.stdout.flush()
    print(f"packtherm {command}: warning: {' '.join(text.split())}", file=sys.stderr)


def warn_grid(command: str, excursions: GridExcursions) -> None:
    """The run's grid excursions, once, if it left the cell's parameter grid."""
    text = excursions.summary()
    if text is not None:
        warn(command, text)
