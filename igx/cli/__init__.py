"""The `igx` command line: parses, calls and renders; everything else lives in igx.runs/agents."""

from __future__ import annotations

import functools

import typer

from igx.cli import output
from igx.cli.bench import bench_command
from igx.cli.catalog import algos_command, envs_app
from igx.cli.compare import compare_command
from igx.cli.export import export_app, import_command
from igx.cli.info import info_command
from igx.cli.listing import ls_command
from igx.cli.logs import logs_command
from igx.cli.manage import rm_command, stop_command
from igx.cli.replay import replay_command
from igx.cli.run import resume_command, run_command
from igx.cli.show import show_command
from igx.cli.tags import note_command, tag_command

EXIT_FAILURE = 1
EXIT_USAGE = 2


def guarded(command):
    """User errors (IgxError) become one line on stderr and exit status 2, never a traceback;
    a full registry disk exits 1: nothing was wrong with the command, it could not be recorded."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        from igx.errors import IgxError

        try:
            return command(*args, **kwargs)
        except IgxError as exc:
            from igx.cli.output import error

            error(str(exc))
            raise typer.Exit(exit_status(exc)) from None

    return wrapper


def exit_status(exc: Exception) -> int:
    from igx.runs.db import RegistryFull  # only on the error path: db imports SQLAlchemy

    return EXIT_FAILURE if isinstance(exc, RegistryFull) else EXIT_USAGE


output.show_flags_without_a_type()  # Typer's help would print `--json <bool>`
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
app.command("tag")(guarded(tag_command))
app.command("note")(guarded(note_command))
app.command("logs")(guarded(logs_command))
for registered in envs_app.registered_commands:
    registered.callback = guarded(registered.callback)
envs_app.registered_callback.callback = guarded(envs_app.registered_callback.callback)
app.add_typer(envs_app, name="envs")
app.command("import")(guarded(import_command))
for registered in export_app.registered_commands:
    registered.callback = guarded(registered.callback)
app.add_typer(export_app, name="export")


def main() -> None:
    app()
