"""One output folder per run: atomic writes, a flat ``metrics.json``.

Every command writes its results under one folder: ``metrics.json`` (flat, named keys, SI units
in the key names), data files (PNG/NPY/PLY), plots (PNG) and a rerun recording.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from twin.errors import TwinError

MetricValue = float | int | str | bool | None


def atomic_write(path: Path, writer: Callable[[Path], None]) -> Path:
    """Write through a temporary file in the same folder, then rename over ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        writer(Path(tmp))
        os.chmod(tmp, 0o644)  # mkstemp creates 0600 files; outputs are meant to be shared
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _plain(value: object) -> MetricValue:
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, (np.integer, int)) and not isinstance(value, bool):
        return int(value)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if value is None or isinstance(value, str):
        return value
    raise TwinError(f"metrics must be flat scalars, got {type(value).__name__}: {value!r}")


class RunDir:
    """An output folder with a flat ``metrics.json`` that is rewritten on every update."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.exists() and not self.path.is_dir():
            raise TwinError(f"--out {self.path} exists and is not a folder")
        self.path.mkdir(parents=True, exist_ok=True)
        self.metrics: dict[str, MetricValue] = {}

    def file(self, name: str) -> Path:
        return self.path / name

    def add_metrics(self, values: Mapping[str, object]) -> None:
        """Merge flat scalar metrics and rewrite ``metrics.json`` atomically."""
        for key, value in values.items():
            self.metrics[key] = _plain(value)
        self.write_json("metrics.json", self.metrics)

    def write_json(self, name: str, obj: object) -> Path:
        text = json.dumps(obj, indent=2, sort_keys=True, default=_json_default)
        return atomic_write(self.file(name), lambda p: p.write_text(text + "\n"))

    def write_text(self, name: str, text: str) -> Path:
        return atomic_write(self.file(name), lambda p: p.write_text(text))

    def write_npy(self, name: str, array: NDArray) -> Path:
        def w(p: Path) -> None:
            with p.open("wb") as fh:
                np.save(fh, array)

        return atomic_write(self.file(name), w)

    def write_png(self, name: str, image: NDArray) -> Path:
        """uint8 (H,W) / (H,W,3) / (H,W,4) or uint16 (H,W) PNG."""
        return atomic_write(self.file(name), lambda p: write_png(p, image))


def write_png(path: Path, image: NDArray) -> None:
    from PIL import Image

    a = np.ascontiguousarray(image)
    if (a.dtype == np.uint16 and a.ndim == 2) or (a.dtype == np.uint8 and a.ndim in (2, 3)):
        Image.fromarray(a).save(path, format="PNG")
    else:
        raise TwinError(f"cannot write a PNG from {a.dtype} array of shape {a.shape}")


def read_png(path: str | Path) -> NDArray:
    """Read a PNG as stored: uint8 grey/RGB/RGBA or uint16 grey."""
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im).copy()


def _json_default(obj: object) -> object:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
