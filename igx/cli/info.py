"""`igx info`: the resolved data directory, database URL (without its password), storage root,
run count, package versions, the igx commit and the machine (CPU, usable cores, vector and bf16
units): what a published figure names so another machine can be compared with it. Never imports
torch.
"""

from __future__ import annotations

import platform
import subprocess
from importlib import metadata
from pathlib import Path

import typer

from igx.cli import output
from igx.cli.listing import open_registry_for_reading
from igx.cli.show import key_value_table


def package_version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def igx_commit() -> str:
    """The checkout's commit igx runs from (with "+changes" where tracked files differ from it)."""
    import igx

    root = Path(igx.__file__).resolve().parent.parent
    if not (root / ".git").exists():
        return "not a git checkout"
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                                text=True, timeout=10)
        changed = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                                 capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return "unknown (git did not answer)"
    if commit.returncode != 0:
        return "unknown (git did not answer)"
    return commit.stdout.strip() + ("+changes" if changed.stdout.strip() else "")


def machine() -> dict:
    from igx.cpu import bf16_units, cpu_model, usable_cores, vector_units

    return {"cpu": cpu_model(), "cores_usable": len(usable_cores()), "vector_units": ", ".join(vector_units()) or "none",
            "bf16_units": ", ".join(bf16_units()) or "none (--precision bf16 would be emulated)",
            "platform": platform.platform()}


def info_command(as_json: bool = typer.Option(False, "--json", help="Print a JSON object.")) -> None:
    """Print the resolved data directory, database URL (without its password), versions, the igx
    commit and the machine (CPU, usable cores, vector and bf16 units)."""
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
        "igx_commit": igx_commit(),
        **machine(),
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
