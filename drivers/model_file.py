"""The NARX model file: a plain `.npz` of float arrays plus one JSON string, never a pickle.

`np.load(allow_pickle=False)` reads it, so an untrusted file cannot run code; before it
does, every member's size and array header are checked against `MAX_BYTES` (a member of a
zip can claim a terabyte of zeros that compress to nothing, or a header can claim a shape
its data does not hold), so a hostile file cannot exhaust memory either. The arrays are
checked by `packtherm.models.forecast.model_arrays`, and any problem is one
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
MAX_BYTES = 16 << 20  # all the arrays of a model file (the shipped one: 15 kB)
MAX_MEMBERS = 64


def save_model(model: NarxModel, path: str | Path) -> None:
    """Write `model` to `path` (.npz)."""
    with Path(path).open("wb") as f:
        np.savez(f, **model_to_arrays(model))  # type: ignore[arg-type]


def load_model(path: str | Path) -> NarxModel:
    """Read and validate a model file; any problem -> `ModelFileError`."""
    path = Path(path)
    _refuse_card(path)
    try:
        _check_members(path)
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise ModelFileError(f"{path}: no such file") from None
    except (zipfile.BadZipFile, EOFError, OSError, KeyError) as exc:
        raise ModelFileError(f"{path}: not a readable .npz model file ({exc})") from None
    except (ValueError, MemoryError) as exc:  # object arrays (pickles), malformed headers
        raise ModelFileError(f"{path}: refused: {exc}") from None
    try:
        return model_from_arrays(data)
    except ModelFileError as exc:
        raise ModelFileError(f"{path}: {exc}") from None


def _check_members(path: Path) -> None:
    """Refuse (ValueError) an .npz whose members hold, or claim, more than `MAX_BYTES`."""
    with zipfile.ZipFile(path) as zf:
        members = zf.infolist()
        if len(members) > MAX_MEMBERS:
            raise ValueError(f"{len(members)} members, a model file has at most {MAX_MEMBERS}")
        total = sum(m.file_size for m in members)
        if total > MAX_BYTES:
            raise ValueError(f"its arrays hold {total:,} bytes, more than {MAX_BYTES:,}")
        for m in members:
            with zf.open(m) as f:
                fmt = np.lib.format
                read = (
                    fmt.read_array_header_1_0
                    if fmt.read_magic(f) == (1, 0)
                    else (fmt.read_array_header_2_0)
                )
                shape, _, dtype = read(f, max_header_size=10_000)
                need = int(np.prod(shape, dtype=object)) * dtype.itemsize
                if need > m.file_size:
                    raise ValueError(
                        f"{m.filename}: its header claims {need:,} bytes, it holds {m.file_size:,}"
                    )


def _refuse_card(path: Path) -> None:
    """The model's card (`train` writes MODEL.json beside MODEL.npz) handed over as the
    model: say so and name the file it describes."""
    try:
        with path.open("rb") as f:
            head = f.read(1)
            if head != b"{":
                return
            card = json.loads(head + f.read(CARD_MAX_BYTES))
    except (OSError, ValueError, RecursionError):
        return
    if isinstance(card, dict) and card.get("schema") == CARD_SCHEMA:
        model = path.with_name(str(card.get("file") or path.with_suffix(".npz").name))
        raise ModelFileError(
            f"{path}: the model's card (its metadata and how it was trained), not the model: "
            f"the model is {model}"
        )
