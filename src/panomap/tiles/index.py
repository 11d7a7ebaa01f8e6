"""The tile index, ``RUN/tiles.json``: the grid, the data, the config, and every tile's bounds,
keyframes, files and progress. It is plain JSON (no code runs when it is read) and is rewritten
atomically after every finished tile, so a killed job resumes from it.
"""

from __future__ import annotations

import json
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from panomap.errors import DataError
from panomap.io.atomic import atomic_write_text
from panomap.tiles.grid import TileGrid

INDEX_NAME = "tiles.json"
TILE_DONE_NAME = "tile.json"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class TileEntry(_Strict):
    core_min_m: tuple[float, float]
    core_max_m: tuple[float, float]
    # The box the tile's model is normalised to: fixed when the tile first trains, so later
    # scans update the same model; points outside it are dropped (and counted) by the trainer.
    box_min_m: tuple[float, float, float] | None = None
    box_max_m: tuple[float, float, float] | None = None
    z_range_m: tuple[float, float]
    points: int = Field(0, description="Usable returns of all its keyframes inside its box.")
    core_points: int = Field(0, description="... and inside its core.")
    keyframes: list[int] = Field(default_factory=list, description="Scan indices, in order.")
    trained_keyframes: int = 0
    dir: str
    attempts: int = 0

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
        return TileIndex.model_validate(json.loads(path.read_text()))
    except (json.JSONDecodeError, UnicodeDecodeError, ValidationError) as err:
        why = err.__class__.__name__
        raise DataError(f"{path}: is not a panomap tile index ({why}).") from None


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
