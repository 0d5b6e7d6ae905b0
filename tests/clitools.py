"""Running the CLI as a user types it (typer's CliRunner) and reading its JSON."""

import json
import sqlite3

from typer.testing import CliRunner

from igx.cli import app


def igx(*args: str):
    result = CliRunner().invoke(app, list(args), catch_exceptions=False)
    return result


def igx_json(*args: str):
    result = igx(*args)
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def dump(path) -> list[str]:
    """A SQLite registry file as SQL statements: equal dumps mean nothing stored changed."""
    connection = sqlite3.connect(path)
    try:
        return list(connection.iterdump())
    finally:
        connection.close()
