"""`igx info`: the resolved data directory, database URL (without its password), storage root,
run count and package versions. Never imports torch.
"""

from __future__ import annotations

import platform
from importlib import metadata

import typer

from igx.cli import output
from igx.cli.listing import open_registry_for_reading
from igx.cli.show import key_value_table


def package_version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def info_command(as_json: bool = typer.Option(False, "--json", help="Print a JSON object.")) -> None:
    """Print the resolved data directory, database URL (without its password) and versions."""
    from igx import __version__
    from igx.runs import paths
    from igx.runs.db_urls import registry_url

    url = paths.database_url()
    registry_url(url)  # a URL no command can use is a configuration error here too (exit 2)
    data = {
        "igx": __version__,
        "igx_home": str(paths.igx_home()),
        "database_url": paths.hide_passwords(url),
        "storage": str(paths.storage_root()),
        "python": platform.python_version(),
        **{name: package_version(name) for name in ("torch", "gymnasium", "minigrid", "sqlalchemy", "typer", "numpy")},
    }
    try:
        data["runs"] = len(open_registry_for_reading().list_runs(limit=None))
    except Exception as exc:  # info must still print what it resolved when the registry is unusable
        data["runs"] = None
        data["registry_error"] = paths.hide_passwords(str(exc))
    if as_json:
        output.print_json(data)
        return
    output.stdout.print(key_value_table("igx info", data))
