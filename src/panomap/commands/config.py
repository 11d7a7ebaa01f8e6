"""``panomap config dump``: the whole config tree as YAML."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from panomap.commands import options

config_app = typer.Typer(help="Show or write configs.", no_args_is_help=True)


@config_app.command("dump")
def config_dump(
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Write here instead of printing.")
    ] = None,
    config: options.Config = None,
    sets: options.Set = None,
) -> None:
    """Print the resolved config (the defaults unless --config is given) as YAML."""
    from rich.console import Console

    from panomap.config import dump_config

    text = dump_config(options.resolve(config, sets), out)
    if out is None:
        typer.echo(text, nl=False)
    else:
        Console().print(f"wrote {out}")


def register(app: typer.Typer) -> None:
    app.add_typer(config_app, name="config")
