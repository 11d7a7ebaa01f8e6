"""The ``panomap`` command line.

Each command lives in its own module of ``panomap.commands`` (named after it) and registers
itself with one line below; heavy imports (torch, Open3D) happen inside the commands so that
``panomap --help`` stays instant. Commands parse, call the library (mostly :class:`panomap.Run`)
and print. Bad input raises :class:`panomap.errors.PanomapError`; :func:`main` prints its one
sentence and exits with status 2, without a traceback.
"""

from __future__ import annotations

import sys
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape

from panomap.commands import (
    baseline,
    bench,
    config,
    convert,
    convert_legacy,
    demo,
    eval,
    eval_instances,
    info,
    instances,
    map,
    mesh,
    prior,
    render,
    simulate,
    view,
)
from panomap.errors import Interrupted, PanomapError
from panomap.version import __version__

app = typer.Typer(
    name="panomap",
    help="City-scale continual neural semantic mapping from LiDAR.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

# One line per command module, in the order `panomap --help` lists them.
info.register(app)
config.register(app)
simulate.register(app)
map.register(app)
mesh.register(app)
eval.register(app)
render.register(app)
instances.register(app)
eval_instances.register(app)
prior.register(app)
baseline.register(app)
convert.register(app)
bench.register(app)
demo.register(app)
view.register(app)
convert_legacy.register(app)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"panomap {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option(
        "--version", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = False,
) -> None:
    """City-scale continual neural semantic mapping from LiDAR."""


def _drop_flag_metavars(cmd) -> None:
    """typer labels every on/off flag ``<bool>`` in --help, as if it took a value; a flag shows
    no value type here (the help text says what it switches). Duck-typed: typer brings its own
    copy of click's classes."""
    for param in [*cmd.params, cmd.get_help_option(cmd.context_class(cmd))]:
        if getattr(param, "is_flag", False) and param.metavar is None:
            param.metavar = ""
    for sub in getattr(cmd, "commands", {}).values():
        _drop_flag_metavars(sub)


def command():
    """The click command behind ``app``, as ``panomap`` runs it."""
    cmd = typer.main.get_command(app)
    _drop_flag_metavars(cmd)
    return cmd


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point."""
    try:
        command()(args=argv, standalone_mode=True)
    except Interrupted as stop:  # Ctrl-C during training, after a checkpoint
        Console(stderr=True).print(escape(str(stop)), highlight=False, soft_wrap=True)
        sys.exit(130)
    except PanomapError as err:
        # escape: a message is plain text, and "[ray]" in "panomap[ray]" is not rich markup.
        Console(stderr=True).print(f"[bold red]error:[/] {escape(str(err))}", highlight=False,
                                   soft_wrap=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
