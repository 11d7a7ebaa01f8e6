"""``panomap convert-legacy PATH``: rewrite pickle-based files once in the safetensors format."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def convert_legacy(
    path: Annotated[Path, typer.Argument(help="An old run folder, or an old prior .pt file.")],
) -> None:
    """Convert an old run folder (checkpoint.pt, scene_model.pt) or prior (NAME.pt and
    NAME.resume.pt) to .safetensors files, reading them with torch.load and weights_only=True."""
    from rich.console import Console

    from panomap.legacy import convert

    con = Console()
    for written in convert(path):
        con.print(f"wrote {written}")
    con.print("The old .pt files were left in place; delete them once the new files work.")


def register(app: typer.Typer) -> None:
    app.command("convert-legacy")(convert_legacy)
