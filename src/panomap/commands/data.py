"""``panomap info`` and ``panomap config``: look at data and configs."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console

config_app = typer.Typer(help="Show or write configs.", no_args_is_help=True)


@config_app.command("dump")
def config_dump(
    out: Path = typer.Option(None, "--out", "-o", help="Write here instead of printing."),
    config: str = typer.Option(None, "--config", "-c", help="A preset name or YAML path."),
) -> None:
    """Write the resolved config (the defaults unless --config is given) as YAML."""
    from panomap.config import dump_config, load_config

    text = dump_config(load_config(config), out)
    if out is None:
        typer.echo(text, nl=False)
    else:
        Console().print(f"wrote {out}")


def register(app: typer.Typer) -> None:
    app.add_typer(config_app, name="config")
