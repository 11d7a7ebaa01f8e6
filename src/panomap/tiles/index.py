"""The tile index, ``RUN/tiles.json``: the grid, the data, the config, and every tile's bounds,
keyframes, files and progress. It is plain JSON (no code runs when it is read) and is rewritten
atomically after every finished tile, so a killed job resumes from it.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from panomap.errors import DataError
from panomap.io.atomic import atomic_write_text
from panomap.tiles.grid import TileGrid

INDEX_NAME = "tiles.json"
TILE_DONE_NAME = "tile.json"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class TileEntry(_Strict):
    core_min_m: tuple[float, float]
    core_max_m: tuple[float, float]
    # The box the tile's model is normalised to: fixed when the tile first trains, so later
    # scans update the same model; points outside it are dropped (and counted) by the trainer.
    box_min_m: tuple[float, float, float] | None = None
    box_max_m: tuple[float, float, float] | None = None
    z_range_m: tuple[float, float]
    points: int = Field(0, ge=0, description="Usable returns of all its keyframes inside its box.")
    core_points: int = Field(0, ge=0, description="... and inside its core.")
    keyframes: list[int] = Field(default_factory=list, description="Scan indices, in order.")
    trained_keyframes: int = Field(0, ge=0)
    dir: str
    attempts: int = Field(0, ge=0)

    @property
    def done(self) -> bool:
        return self.box_min_m is not None and self.trained_keyframes == len(self.keyframes)


class TileIndex(_Strict):
    format: int = 1
    kind: str = "panomap tiled map"
    grid: dict
    data: dict = Field(description="root, sequence, dataloader of the mapped dataset.")
    config_file: str = "config.yaml"
    storage: str = Field(description="Where the tile folders are: relative to the run or not.")
    surveyed: list[int] = Field(default_factory=list, description="Keyframe scans surveyed.")
    tiles: dict[str, TileEntry] = Field(default_factory=dict)

    def tile_grid(self) -> TileGrid:
        g = self.grid
        return TileGrid(float(g["size_m"]), float(g["overlap_m"]), tuple(g["origin_m"]))

    def tile_dir(self, run_dir: Path, tid: str) -> Path:
        return Path(run_dir) / self.tiles[tid].dir

    def pending(self, min_points: int) -> list[str]:
        """Tiles with keyframes not trained yet whose core holds ``min_points`` returns, in the
        order the drive first sees them."""
        todo = [t for t, e in self.tiles.items()
                if not e.done and e.keyframes and e.core_points >= min_points]
        return sorted(todo, key=lambda t: (self.tiles[t].keyframes[0], t))


def read_index(run_dir: Path) -> TileIndex:
    path = Path(run_dir) / INDEX_NAME
    if not path.is_file():
        raise DataError(f"{path}: no such file; is {run_dir} a tiled run (`map --tiles`)?")
    try:
        index = TileIndex.model_validate(json.loads(path.read_text()))
    except (json.JSONDecodeError, UnicodeDecodeError, ValidationError, RecursionError) as err:
        why = err.__class__.__name__
        raise DataError(f"{path}: is not a panomap tile index ({why}).") from None
    problem = _problem(index, Path(run_dir))
    if problem:
        raise DataError(f"{path}: is not a panomap tile index ({problem}).")
    return index


_TILE_ID = re.compile(r"x-?[0-9]{1,9}_y-?[0-9]{1,9}")


def _finite(x, low: float = -math.inf) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) and x >= low


def _problem(index: TileIndex, run_dir: Path) -> str | None:
    """What makes a parsed index unusable, checked before any of it sizes a grid, names a data
    set or a folder: a shared run folder's index must not make a resumed job write outside the
    tile storage it declares, nor fail later with a KeyError."""
    g = index.grid
    if set(g) != {"size_m", "overlap_m", "origin_m"} or not _finite(g["size_m"], 1e-6) or \
            not _finite(g["overlap_m"], 0.0) or g["overlap_m"] >= g["size_m"] or \
            not isinstance(g["origin_m"], list) or len(g["origin_m"]) != 2 or \
            not all(_finite(v) for v in g["origin_m"]):
        return "its grid is not a positive size_m, an overlap_m below it and a 2-D origin_m"
    d = index.data
    if set(d) != {"root", "sequence", "dataloader"} or not isinstance(d["root"], str) or \
            not isinstance(d["sequence"], str) or not isinstance(d["dataloader"], str | None):
        return "its data is not a root, a sequence and a dataloader given as strings"
    storage = index.storage.rstrip("/")
    if not storage or "\x00" in storage:
        return "its storage is empty"
    if not Path(storage).is_absolute():  # the default: tile folders inside the run
        root = run_dir.resolve()
        if not (run_dir / storage).resolve().is_relative_to(root) or \
                (run_dir / storage).resolve() == root:
            return f"its storage '{storage}' leads out of the run folder"
    for tid, e in index.tiles.items():
        if not _TILE_ID.fullmatch(tid):
            return f"'{tid}' is not a tile id like x0_y-1"
        if e.dir != f"{storage}/{tid}":
            return f"tile {tid}'s folder is '{e.dir}', not {storage}/{tid}"
        if e.trained_keyframes > len(e.keyframes) or any(k < 0 for k in e.keyframes):
            return f"tile {tid} has more trained keyframes than keyframes, or a negative one"
    if any(k < 0 for k in index.surveyed):
        return "it lists a negative surveyed scan"
    return None


def write_index(run_dir: Path, index: TileIndex) -> Path:
    return atomic_write_text(Path(run_dir) / INDEX_NAME, index.model_dump_json(indent=1))


def is_tiled_run(run_dir: Path) -> bool:
    return (Path(run_dir) / INDEX_NAME).is_file()


def read_tile_done(tile_dir: Path) -> dict | None:
    """The marker a tile writes after its export: how many keyframes its model has seen."""
    path = Path(tile_dir) / TILE_DONE_NAME
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        return None  # a foreign file: the tile is simply trained again from its checkpoint
