"""`igx tag` and `igx note`: what people write on runs to find them again and tell them apart.

Tags are key=value, one value per key and run (`igx ls --tag key=value` finds them); notes are
free text, appended, never rewritten. Both are stored in the registry beside the run, never in
its row: tagging a running run leaves its worker's claim and status alone.
"""

from __future__ import annotations

from typing import Optional

import typer

from igx.cli import output
from igx.cli.choices import complete_run_id
from igx.errors import ConfigError

TAG_USAGE = "igx tag ID... key=value... [--remove KEY]"
MAX_KEY = 64


def check_key(key: str, what: str) -> str:
    key = key.strip()
    if not key or len(key) > MAX_KEY or any(char.isspace() for char in key):
        raise ConfigError(f"{what}: a tag key is 1 to {MAX_KEY} characters without spaces, got {key!r}")
    return key


def parse_tag(text: str, what: str) -> tuple[str, str]:
    """('key', 'value') from 'key=value'; ConfigError naming `what` ('--tag') otherwise."""
    key, sep, value = text.partition("=")
    if not sep:
        raise ConfigError(f"{what} {text!r} is not key=value (e.g. baseline=yes)")
    key = check_key(key, f"{what} {text!r}")
    if not value.strip():
        raise ConfigError(f"{what} {text!r} has no value; remove a tag with `igx tag ID --remove {key}`")
    return key, value.strip()


def parse_tag_filters(texts: list[str] | None) -> dict[str, str]:
    """`--tag key=value` options (repeatable: all must hold) as a dict."""
    wanted: dict[str, str] = {}
    for text in texts or []:
        key, value = parse_tag(text, "--tag")
        if wanted.get(key, value) != value:
            raise ConfigError(f"--tag {key}={wanted[key]} and --tag {key}={value}: a run has one value per tag key")
        wanted[key] = value
    return wanted


def split_ids_and_tags(words: list[str], removing: bool) -> tuple[list[str], dict[str, str]]:
    """Run ids come first, then key=value tags; a word without '=' after the first tag, or no
    tag at all (unless --remove is given), is an error naming the word."""
    first_tag = next((i for i, word in enumerate(words) if "=" in word), len(words))
    ids, pairs = words[:first_tag], words[first_tag:]
    if not ids:
        raise ConfigError(f"name the runs before their tags: {TAG_USAGE}")
    if not pairs and not removing:
        if len(ids) == 1:
            raise ConfigError(f"no tag given for {ids[0]}: {TAG_USAGE}")
        raise ConfigError(f"{ids[-1]!r} is not key=value (e.g. baseline=yes): {TAG_USAGE}")
    tags: dict[str, str] = {}
    for pair in pairs:
        key, value = parse_tag(pair, "tag")
        tags[key] = value
    return ids, tags


def fmt_tags(tags: dict[str, str]) -> str:
    return " ".join(f"{key}={value}" for key, value in sorted(tags.items()))


def tag_command(
    words: list[str] = typer.Argument(..., metavar="ID|KEY=VALUE", autocompletion=complete_run_id,
                                      help="Run ids (or unique prefixes), then key=value tags."),
    remove: Optional[list[str]] = typer.Option(None, "--remove", metavar="KEY",
                                               help="Remove the tag KEY (repeatable)."),
) -> None:
    """Tag runs with key=value (setting a key again replaces its value); `igx ls --tag key=value`
    finds them, `igx show` and `igx ls --json` list them. Safe on running runs."""
    removed = [check_key(key, "--remove") for key in remove or []]
    ids, tags = split_ids_and_tags(list(words), removing=bool(removed))
    both = sorted(set(tags) & set(removed))
    if both:
        raise ConfigError(f"tag {both[0]!r} is both set and removed: choose one")
    from igx.runs.registry import Registry

    registry = Registry()
    full = registry.resolve_ids(ids)
    for run_id, now in registry.set_tags(full, tags, removed).items():
        output.notice(f"{run_id}: {fmt_tags(now) or 'no tags'}")


def note_command(
    run_id: str = typer.Argument(..., metavar="ID", autocompletion=complete_run_id, help="Run id or unique prefix."),
    words: list[str] = typer.Argument(..., metavar="TEXT", help="The note (quoted, or the rest of the line)."),
) -> None:
    """Append a note to a run (what it was for, what went wrong); `igx show` lists its notes with
    their time, `igx ls --json` carries them. Safe on running runs."""
    text = " ".join(words).strip()
    if not text:
        raise ConfigError(f"a note needs text: igx note {run_id} \"what this run is for\"")
    from igx.runs.registry import Registry

    registry = Registry()
    (full,) = registry.resolve_ids([run_id])
    registry.add_note(full, text)
    output.notice(f"{full}: {len(registry.notes_for([full])[full])} note(s)")
