"""One-time conversion of pickle-based files (``torch.save``) to panomap's safetensors format.

Old run folders hold ``checkpoint.pt`` and ``scene_model.pt``; old priors are ``NAME.pt`` with a
``NAME.resume.pt`` beside them. They are read with ``torch.load(weights_only=True)``, whose
unpickler builds only tensors and plain containers; the numpy arrays in these files need a few
numpy globals, which are allowed by name, and only when the file asks for nothing else. A file
that asks for any other global is refused without being loaded.
"""

from __future__ import annotations

import importlib
from pathlib import Path

from panomap.errors import DataError
from panomap.run.folder import RunFolder
from panomap.runlock import run_lock

# The globals torch.save'd numpy arrays and scalars need, and nothing that can run a command.
_NUMPY_GLOBALS = {
    "numpy.core.multiarray._reconstruct", "numpy._core.multiarray._reconstruct",
    "numpy.core.multiarray.scalar", "numpy._core.multiarray.scalar",
    "numpy.ndarray", "numpy.dtype",
}
_NUMPY_DTYPES = {"Float16DType", "Float32DType", "Float64DType", "Int8DType", "Int16DType",
                 "Int32DType", "Int64DType", "UInt8DType", "UInt16DType", "UInt32DType",
                 "UInt64DType", "BoolDType"}


def _allowed(name: str) -> bool:
    mod, _, attr = name.rpartition(".")
    return name in _NUMPY_GLOBALS or (mod == "numpy.dtypes" and attr in _NUMPY_DTYPES)


def _resolve(name: str):
    mod, _, attr = name.rpartition(".")
    return getattr(importlib.import_module(mod), attr)


def load_legacy(path: Path) -> dict:
    """Read an old ``.pt`` file without running code from it; a DataError names a bad file."""
    import torch

    path = Path(path)
    try:
        wanted = torch.serialization.get_unsafe_globals_in_checkpoint(str(path))
    except Exception as err:  # not a torch zip file, truncated, unreadable
        raise DataError(f"{path}: is not a readable torch file ({err.__class__.__name__}).") \
            from None
    refused = [g for g in wanted if not _allowed(g)]
    if refused:
        raise DataError(f"{path}: asks to import {refused[0]} when loaded, which a panomap file "
                        "never does; it was not loaded.")
    try:
        import numpy as np

        # The dtype classes are not listed by get_unsafe_globals_in_checkpoint (they come from
        # numpy.dtype's own reduce), so the numeric ones are allowed alongside it.
        dtypes = [getattr(np.dtypes, d) for d in sorted(_NUMPY_DTYPES) if hasattr(np.dtypes, d)]
        with torch.serialization.safe_globals([_resolve(g) for g in wanted] + dtypes):
            blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:
        raise DataError(f"{path}: cannot be read with weights_only=True "
                        f"({err.__class__.__name__}).") from None
    if not isinstance(blob, dict):
        raise DataError(f"{path}: is not a panomap file (it holds no dict).")
    return blob


def _convert_run(run: Path) -> list[Path]:
    from panomap.io import tensorfile
    from panomap.scene.checkpoint import LEGACY

    RunFolder(run).check_links()  # an old, untrusted folder: refuse links before any write
    written = []
    for old, (new, kind) in LEGACY.items():
        src = run / old
        if src.is_file():
            blob = load_legacy(src)
            if isinstance(blob.get("format"), int):
                blob["format"] = 2
            written.append(tensorfile.save(run / new, blob, kind))
    return written


def _convert_prior(path: Path) -> list[Path]:
    from panomap.instance.prior import CarPrior
    from panomap.instance.train_prior import RESUME_KIND, resume_path
    from panomap.io import tensorfile

    blob = load_legacy(path)
    if blob.get("format") != "panomap-car-prior-1":
        raise DataError(f"{path}: is not a panomap car prior or run file.")
    out = path.with_suffix(".safetensors")
    CarPrior.from_blob(blob, path).save(out)  # checks every part's shape and dtype first
    written = [out]
    old_resume = path.with_name(path.stem + ".resume.pt")
    if old_resume.is_file():
        written.append(tensorfile.save(resume_path(out), load_legacy(old_resume), RESUME_KIND))
    return written


def convert(path: Path) -> list[Path]:
    """Convert a run folder or a prior ``.pt`` file; returns the files written. The old files
    are left in place (delete them once the new ones work)."""
    path = Path(path)
    if path.is_dir():
        with run_lock(path):
            written = _convert_run(path)
        if not written:
            raise DataError(f"{path}: holds no checkpoint.pt or scene_model.pt to convert.")
        return written
    if path.is_file() and path.suffix == ".pt":
        return _convert_prior(path)
    raise DataError(f"{path}: is neither a run folder nor a .pt prior file.")
