"""Registry URLs a user may set: the unusable ones are one line (exit 2) from every command that
opens the registry, naming the URL without its password and what would be valid; the file form
(`IGX_DATABASE_URL_FILE`, how Ray tasks get the URL) resolves like the variable."""

from __future__ import annotations

import pytest

from clitools import igx, igx_json
from igx.errors import ConfigError
from igx.runs import paths

PASSWORD = "pw-Kq7zX9"
BAD_URLS = {
    "bad port": (f"postgresql://u:{PASSWORD}@localhost:notaport/igx", "port is not a number"),
    "in memory": ("sqlite://", "in-memory"),
    "in memory, named": ("sqlite:///:memory:", "in-memory"),
    "in memory, URI": ("sqlite:///file:x?mode=memory&uri=true", "in-memory"),
    "another database": (f"mysql://u:{PASSWORD}@localhost/igx", "not mysql"),
    "not a URL": ("registry.db", "not a database URL"),
}
# every command that opens the registry, with arguments that get it that far
COMMANDS = {
    "ls": ["ls"], "ls -q": ["ls", "-q"], "show": ["show", "abcd"], "info": ["info"], "info --json": ["info", "--json"],
    "stop": ["stop", "abcd"], "rm": ["rm", "abcd", "--yes"], "resume": ["resume"], "compare": ["compare"],
    "replay": ["replay", "abcd"],
    "run": ["run", "--algo", "ppo", "--env", "example_1", "--frames", "2048", "--set", "eval_episodes=16"],
}


def assert_one_line_error(result, *fragments: str) -> None:
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.output
    assert "Traceback" not in result.output and PASSWORD not in result.output
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


@pytest.mark.parametrize("command", list(COMMANDS))
@pytest.mark.parametrize("kind", list(BAD_URLS))
def test_an_unusable_url_is_one_line_naming_it_and_what_is_valid(igx_home, monkeypatch, kind, command):
    url, why = BAD_URLS[kind]
    monkeypatch.setenv("IGX_DATABASE_URL", url)
    result = igx(*COMMANDS[command])
    assert_one_line_error(result, paths.hide_passwords(url), why, "sqlite:////", "postgresql://")
    assert not (igx_home / "registry.db").exists()  # no registry was made in its place


def test_the_url_is_named_without_its_password():
    assert paths.hide_passwords(f"postgresql://u:{PASSWORD}@localhost:notaport/igx") == \
        "postgresql://u:***@localhost:notaport/igx"


def test_an_unreachable_server_is_one_line_without_the_password(igx_home, monkeypatch):
    """libpq's message has a second line (a hint); the error stays one line."""
    monkeypatch.setenv("IGX_DATABASE_URL", f"postgresql://u:{PASSWORD}@127.0.0.1:1/igx")
    assert_one_line_error(igx("ls"), "postgresql+psycopg://u:***@127.0.0.1:1/igx", "Connection refused")


def test_the_url_file_names_the_registry_and_the_variable_wins(igx_home, tmp_path, monkeypatch):
    in_file, in_variable = tmp_path / "file.db", tmp_path / "variable.db"
    url_file = tmp_path / "url"
    url_file.write_text(f"sqlite:///{in_file}\n")
    monkeypatch.setenv("IGX_DATABASE_URL_FILE", str(url_file))
    run = ["run", "--algo", "ppo", "--env", "example_1", "--frames", "2048", "--eval-every", "2048",
           "--set", "eval_episodes=16", "--jobs", "1"]
    assert igx(*run).exit_code == 0
    assert in_file.exists() and not (igx_home / "registry.db").exists()
    assert [r["status"] for r in igx_json("ls", "--json")] == ["finished"]  # the worker used it too
    monkeypatch.setenv("IGX_DATABASE_URL", f"sqlite:///{in_variable}")
    assert paths.database_url() == f"sqlite:///{in_variable}"
    assert igx_json("ls", "--json") == []


@pytest.mark.parametrize("content, fragment", [(None, "cannot be read"), ("  \n", "is empty"),
                                               ("sqlite://", "in-memory")])
def test_a_url_file_that_cannot_serve_is_one_line(igx_home, tmp_path, monkeypatch, content, fragment):
    url_file = tmp_path / "url"
    if content is not None:
        url_file.write_text(content)
    monkeypatch.setenv("IGX_DATABASE_URL_FILE", str(url_file))
    assert_one_line_error(igx("ls"), fragment)
    with pytest.raises(ConfigError):
        from igx.runs.registry import Registry

        Registry()
