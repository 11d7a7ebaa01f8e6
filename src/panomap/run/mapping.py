"""``Run.map``: a run folder mapped from a dataset, the whole of ``panomap map``.

It decides what the command used to: a new run or a resumed one (and what a resume may not
change), one model or tiles, the data's poses or estimated ones, and the callbacks training
calls (the live view is one). The command only parses its options and prints the summary.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from panomap.config import Config, with_overrides
from panomap.errors import ConfigError

if TYPE_CHECKING:
    from panomap.run.stages import Run

# Callbacks for ``Trainer.callbacks``, or a function of the run that makes them (the live view
# needs the run's config and name, known only once the run is opened or created).
Callbacks = Iterable[Callable] | Callable[["Run"], Iterable[Callable]]


def check_tile_options(tiled: bool, workers: int | None, ray_address: str | None,
                       storage: Path | None) -> None:
    if not tiled and (workers is not None or ray_address is not None or storage is not None):
        raise ConfigError("--workers, --ray-address and --storage train tiles: add --tiles SIZE_M.")
    if ray_address is not None and workers is None:
        raise ConfigError("--ray-address joins a Ray cluster for --workers N: give --workers too.")
    if workers is not None:
        from panomap.tiles.ray_runner import import_ray

        import_ray()  # the one sentence naming the extra, before any work


def _is_tiled(cls: type[Run], out: Path | None, resume: bool, cfg: Config | None) -> bool:
    if not resume:
        return (cfg or Config()).tiles.size_m is not None
    # A tiled run killed before its first index write has only its config to say so.
    folder = cls(out)
    return folder.tiles_index.is_file() or (folder.config_path.is_file()
                                            and folder.config.tiles.size_m is not None)


def map_run(cls: type[Run], data: Path, out: Path | None = None, config: Config | None = None,
            sequence: str = "00", dataloader: str | None = None,
            reader: dict[str, Any] | None = None, resume: bool = False,
            overwrite: bool = False, force: bool = False, max_scans: int | None = None,
            odometry: str | None = None, device: str | None = None,
            workers: int | None = None, ray_address: str | None = None,
            storage: Path | None = None, progress: bool = True,
            callbacks: Callbacks = ()) -> tuple[Run, dict]:
    """See :meth:`panomap.run.Run.map`."""
    if resume and out is None:
        raise ConfigError("--resume continues the run in --out; name it with --out RUN.")
    reader = dict(reader or {})  # a recording reader's options (None: not given)
    tiled = _is_tiled(cls, out, resume, config)
    if resume and (config is not None or overwrite or storage is not None
                   or (max_scans is not None and not tiled)):
        raise ConfigError("--resume continues a run with its own config.yaml; drop --config, "
                          "--set, --max-scans, --tiles, --overlap-m, --storage and --overwrite.")
    check_tile_options(tiled, workers, ray_address, storage)
    if config is not None and max_scans is not None:
        config = with_overrides(config, "--max-scans", data={"max_scans": max_scans})
    elif max_scans is not None and not resume:
        config = with_overrides(Config(), "--max-scans", data={"max_scans": max_scans})
    if tiled:
        if odometry is not None or any(v is not None for v in reader.values()):
            raise ConfigError("--tiles maps posed SemanticKITTI or folder data (every tile reads "
                              "its own scans); drop --odometry and the recording options.")
        return _map_tiles(cls, data, out, config, sequence, dataloader, resume, overwrite,
                          max_scans, device, workers, ray_address, storage, progress)
    return _map_one(cls, data, out, config, sequence, dataloader, reader, resume, overwrite,
                    force, odometry, device, progress, callbacks)


def _map_tiles(cls, data, out, config, sequence, dataloader, resume, overwrite, max_scans,
               device, workers, ray_address, storage, progress) -> tuple[Run, dict]:
    if resume:
        run = cls.open(out)
        if max_scans is not None:  # the drive grew: map its scans up to the new count
            run.write_config(with_overrides(run.config, "--max-scans",
                                            data={"max_scans": max_scans}))
    else:
        run = cls.create(out, config, data, sequence, dataloader, overwrite=overwrite)
    summary = run.train_tiles(data, sequence, dataloader, device, resume=resume, workers=workers,
                              ray_address=ray_address, storage=storage, progress=progress)
    return run, summary


def _map_one(cls, data, out, config, sequence, dataloader, reader, resume, overwrite, force,
             odometry, device, progress, callbacks) -> tuple[Run, dict]:
    from panomap.io import open_dataset
    from panomap.run.notes import notes
    from panomap.run.refusal import locked_run_folder

    if resume and odometry is None:
        odometry = cls(out).odometry  # a run mapped on estimated poses resumes on them
    dataset = None
    if odometry is None:  # opened first: a bad path is one sentence before any folder is made
        dataset = open_dataset(data, sequence=sequence, dataloader=dataloader, **reader)
    # The lock is taken before --overwrite clears anything (a timestamped folder is new); a
    # folder this call made is removed again if the command is refused before any result.
    with locked_run_folder(out) if out is not None else contextlib.nullcontext():
        if resume:
            run = cls.open(out)
            if not run.config_path.is_file():
                raise ConfigError(f"{run.config_path}: does not exist, so there is no run to "
                                  "resume.")
            run.record_data(data, sequence, dataloader, reader, odometry)
        else:
            run = cls.create(out, config, data, sequence, dataloader, overwrite=overwrite,
                             data_options=reader, poses=odometry or "data")
        if odometry is not None:
            from panomap.run.odometry import odometry_dataset

            # The config's share of a rotation a sensor frame must cover goes to the reader and
            # into run.json, so that every later stage reads the same frames as the poses.
            reader = reader | {"min_frame_rotation_share":
                               run.config.data.min_frame_rotation_share}
            run.record_data(data, sequence, dataloader, reader, odometry)

            dataset = odometry_dataset(run, data, odometry, sequence, dataloader, reader,
                                       progress=progress, reuse=resume)
        made = tuple(callbacks(run) if callable(callbacks) else callbacks)
        summary = run.train(dataset, device=device, resume=resume, force=force,
                            progress=progress, callbacks=made)
        if odometry is not None and not summary.get("already_complete"):
            from panomap.run.refine import refine_rounds

            dataset, summary = refine_rounds(run, dataset, summary, device, progress, made)
        dropped = getattr(getattr(dataset, "scans", dataset), "dropped_frames", None)
        if dropped is not None:  # a sensor recording: how many partial frames were left out
            summary["partial_frames_dropped"] = int(dropped)
            summary["partial_frames_kept"] = bool(reader.get("keep_partial_frames"))
            run.write_json(run.map_summary, summary)
        # A callback with a report of its own (the live view's) adds it to the summary, and
        # so do the poses' quality and what the run lacks (panomap.run.notes); a finished run
        # resumed has them in its summary already and writes nothing.
        reports = {c.summary_name: c.summary() for c in made if hasattr(c, "summary_name")}
        if not summary.get("already_complete"):
            reports |= notes(run, dataset, summary)
        if reports:
            summary |= reports
            run.write_json(run.map_summary, summary)
    return run, summary
