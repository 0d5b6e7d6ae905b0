"""Running the CLI as a user types it (typer's CliRunner) and reading its JSON."""

import json

from typer.testing import CliRunner

from igx.cli import app


def igx(*args: str):
    result = CliRunner().invoke(app, list(args), catch_exceptions=False)
    return result


def igx_json(*args: str):
    result = igx(*args)
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)
