"""The NARX model file: a plain `.npz` of float arrays plus one JSON string, never a pickle.

`np.load(allow_pickle=False)` reads it, so an untrusted file cannot run code; the arrays
are checked by `packtherm.models.forecast.model_arrays`, and any problem is one
`ModelFileError` naming the file. `train` writes a card (MODEL.json: metrics, seeds,
training-data hash, the command that rebuilds it) beside MODEL.npz; a card handed over
as the model is refused with the name of the file it describes.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from packtherm.models.forecast.model_arrays import (
    ModelFileError,
    model_from_arrays,
    model_to_arrays,
)
from packtherm.models.forecast.network import NarxModel

CARD_SCHEMA = "packtherm.narx-card/1"  # MODEL.json, which `train` writes beside MODEL.npz
CARD_MAX_BYTES = 4 << 20


def save_model(model: NarxModel, path: str | Path) -> None:
    """Write `model` to `path` (.npz)."""
    with Path(path).open("wb") as f:
        np.savez(f, **model_to_arrays(model))  # type: ignore[arg-type]


def load_model(path: str | Path) -> NarxModel:
    """Read and validate a model file; any problem -> `ModelFileError`."""
    path = Path(path)
    _refuse_card(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise ModelFileError(f"{path}: no such file") from None
    except (zipfile.BadZipFile, EOFError, OSError, KeyError) as exc:
        raise ModelFileError(f"{path}: not a readable .npz model file ({exc})") from None
    except ValueError as exc:  # object arrays (pickles) and malformed array headers
        raise ModelFileError(f"{path}: refused: {exc}") from None
    try:
        return model_from_arrays(data)
    except ModelFileError as exc:
        raise ModelFileError(f"{path}: {exc}") from None


def _refuse_card(path: Path) -> None:
    """The model's card (`train` writes MODEL.json beside MODEL.npz) handed over as the
    model: say so and name the file it describes."""
    try:
        with path.open("rb") as f:
            head = f.read(1)
            if head != b"{":
                return
            card = json.loads(head + f.read(CARD_MAX_BYTES))
    except (OSError, ValueError):
        return
    if isinstance(card, dict) and card.get("schema") == CARD_SCHEMA:
        model = path.with_name(str(card.get("file") or path.with_suffix(".npz").name))
        raise ModelFileError(
            f"{path}: the model's card (its metadata and how it was trained), not the model: "
            f"the model is {model}"
        )
