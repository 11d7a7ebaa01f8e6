"""The ``panomap`` command line.

Each concern registers its commands from its own module in ``panomap.commands``; heavy imports
(torch, Open3D) happen inside the commands so that ``panomap --help`` stays instant.
Bad input raises :class:`panomap.errors.PanomapError`; :func:`main` prints its one sentence and
exits with status 2, without a traceback.
"""

from __future__ import annotations

import sys

import typer
from rich.console import Console

from panomap.commands import data, demo, instances, mapping, meshing, scoring, simulate
from panomap.errors import PanomapError

app = typer.Typer(
    name="panomap",
    help="City-scale continual neural semantic mapping from LiDAR.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

for _module in (data, simulate, mapping, meshing, scoring, instances, demo):
    _module.register(app)


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point."""
    try:
        app(args=argv, standalone_mode=True)
    except PanomapError as err:
        Console(stderr=True).print(f"[bold red]error:[/] {err}", highlight=False, soft_wrap=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
