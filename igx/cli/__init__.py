"""The `igx` command line: parses, calls and renders; everything else lives in igx.runs/agents."""

from __future__ import annotations

import functools

import typer

from igx.cli.bench import bench_command
from igx.cli.catalog import algos_command, envs_app
from igx.cli.compare import compare_command
from igx.cli.listing import info_command, ls_command, show_command
from igx.cli.manage import rm_command, stop_command
from igx.cli.replay import replay_command
from igx.cli.run import resume_command, run_command

EXIT_USAGE = 2


def guarded(command):
    """User errors (IgxError) become one line on stderr and exit status 2, never a traceback."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        from igx.errors import IgxError

        try:
            return command(*args, **kwargs)
        except IgxError as exc:
            from igx.cli.output import error

            error(str(exc))
            raise typer.Exit(EXIT_USAGE) from None

    return wrapper


app = typer.Typer(
    name="igx",
    help="Learning from impossibly good experts: train the paper's algorithms, track runs, draw its figures.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
for name, command in (("run", run_command), ("resume", resume_command), ("ls", ls_command),
                      ("show", show_command), ("stop", stop_command), ("rm", rm_command),
                      ("info", info_command), ("algos", algos_command), ("compare", compare_command),
                      ("replay", replay_command), ("bench", bench_command)):
    app.command(name)(guarded(command))
for registered in envs_app.registered_commands:
    registered.callback = guarded(registered.callback)
envs_app.registered_callback.callback = guarded(envs_app.registered_callback.callback)
app.add_typer(envs_app, name="envs")


def main() -> None:
    app()
