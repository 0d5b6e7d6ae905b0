"""`igx ls`: the runs table, its filters and how it gives way in a narrow terminal; and
`open_registry_for_reading`, with which every reading command (`ls`, `show`, `info`, `compare`,
`export`, `replay`) opens the registry. Reading commands never import torch.

Everything shown comes from the registry (run names, tags, configuration) and may contain "[...]":
it goes into Rich escaped, so it prints as it is and is never taken for markup; only the styling
written here is markup.
"""

from __future__ import annotations

import sys
from typing import Optional

import typer
from rich.markup import escape
from rich.table import Table

from igx.cli import output
from igx.cli.choices import complete_algorithm, complete_environment, complete_group
from igx.cli.live import styled
from igx.cli.tags import fmt_tags
from igx.errors import ConfigError
from igx.runs.records import STATUSES


def open_registry_for_reading():
    from igx.runs.registry import Registry

    return Registry()


def ls_command(
    status: Optional[str] = typer.Option(None, "--status", help=f"Only runs with this status ({', '.join(STATUSES)})."),
    algo: Optional[str] = typer.Option(None, "--algo", autocompletion=complete_algorithm, help="Only runs of this algorithm."),
    env: Optional[str] = typer.Option(None, "--env", autocompletion=complete_environment, help="Only runs on this environment."),
    group: Optional[str] = typer.Option(None, "--group", autocompletion=complete_group,
                                        help="Only runs of this configuration group (its hash or a unique prefix)."),
    tags: Optional[list[str]] = typer.Option(None, "--tag", metavar="KEY=VALUE",
                                             help="Only runs tagged KEY=VALUE (`igx tag`); repeatable: all must hold."),
    limit: int = typer.Option(50, "--limit", help="Show at most N runs, most recent first."),
    show_all: bool = typer.Option(False, "--all", help="Show every run (no limit)."),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON list of run objects (with their tags and notes)."),
    quiet: bool = typer.Option(False, "-q", "--quiet", help="Print run ids only, one per line."),
) -> None:
    """List runs: id, name, status, frames, last evaluation return, age, and their tags.

    Runs of one name (env, algo) but several configuration groups get a column per differing key."""
    if status is not None and status not in STATUSES:
        raise ConfigError(f"unknown status {status!r}; valid: {', '.join(STATUSES)}")
    if limit < 1 and not show_all:
        raise ConfigError(f"--limit must be at least 1, got {limit}")
    fmt = output.one_output_format({"--json": as_json, "--quiet": quiet})
    from igx.cli.choices import canonical_algo_filter, canonical_env_filter
    from igx.cli.tags import parse_tag_filters

    wanted_tags = parse_tag_filters(tags)
    selection = dict(status=status, algo=canonical_algo_filter(algo), env=canonical_env_filter(env),
                     tags=wanted_tags, limit=None if show_all else limit)
    registry = open_registry_for_reading()
    selection["group"] = registry.resolve_group(group) if group is not None else None
    matches_nothing = group is not None and selection["group"] is None
    if fmt == "--quiet":  # ids only: no run's configuration needs decoding (seconds on 100,000 runs)
        ids = [] if matches_nothing else registry.list_run_ids(**selection)
        sys.stdout.write("".join(f"{run_id}\n" for run_id in ids))
        return
    runs = [] if matches_nothing else registry.list_runs(**selection)
    if fmt == "--json":
        output.print_json(runs_json(registry, runs))
    elif not runs:
        filters = [("--status", status), ("--algo", algo), ("--env", env), ("--group", group), ("--tag", tags)]
        output.notice(output.no_runs_message(output.typed_filters(filters)))
    else:
        output.stdout.print(runs_table(runs, registry.tags_for([r.id for r in runs])))


def runs_json(registry, runs) -> list[dict]:
    ids = [r.id for r in runs]
    tags, notes = registry.tags_for(ids), registry.notes_for(ids)
    return [{**r.to_json(), "tags": tags[r.id], "notes": [n.to_json() for n in notes[r.id]]} for r in runs]


def runs_table(runs, tags: dict[str, dict] | None = None, width: int | None = None) -> Table:
    """The `igx ls` table; configuration keys that differ between groups of one name, and the
    tags, are columns only when there is something to show. In a narrow terminal the tags give
    way first, then the differing keys, the name last; nothing is cut, long cells wrap."""
    tags = tags or {}
    differing = output.differing_config_keys([((r.env, r.algo), r.group, r.config) for r in runs])
    tagged = any(tags.get(r.id) for r in runs)
    columns = ["id", "name", "status", *differing, "frames", "last eval", "age", *(["tags"] if tagged else [])]
    rows = [[run.id, run.name, run.status, *(output.fmt_config_value(run.config.get(key)) for key in differing),
             output.fmt_frames(run.frames, run.frames_total), output.fmt_return(run.last_eval_return),
             output.age(run.created_at), *([fmt_tags(tags.get(run.id, {}))] if tagged else [])] for run in runs]
    limits = output.squeezed_widths(columns, rows, width or output.stdout.width, narrowing_steps(columns, rows))
    table = Table(box=None, pad_edge=False)
    for index, column in enumerate(columns):
        left = column in ("id", "name", "status", "tags")
        table.add_column(escape(column), justify="left" if left else "right", overflow="fold",
                         max_width=limits.get(index), no_wrap=index not in limits)
    for row, run in zip(rows, runs):
        cells = [escape(cell) for cell in row]
        cells[columns.index("status")] = styled(run.status)
        table.add_row(*cells)
    return table


def narrowing_steps(columns: list[str], rows: list[list[str]]) -> list[tuple[int, int]]:
    """How `igx ls` gives way in a narrow terminal: first what wraps harmlessly (tags between
    tags, headers of differing keys and of `last eval` above their values), then tags folded,
    the name last; ids, statuses and values never."""
    def values(index):
        return [row[index] for row in rows]

    index_of = {column: index for index, column in enumerate(columns)}
    differing = [i for i, column in enumerate(columns) if i > index_of["status"] and i < index_of["frames"]]
    tags = [index_of["tags"]] if "tags" in index_of else []
    harmless = [*((i, output.longest_word(values(i))) for i in tags),
                *((i, max([*map(len, values(i)), min(len(columns[i]), HEADER_FOLDED)])) for i in differing),
                (index_of["last eval"], max(map(len, values(index_of["last eval"])), default=1))]
    return [*harmless, *((i, TAGS_FOLDED) for i in tags), (index_of["name"], NAME_FOLDED)]


HEADER_FOLDED = 8  # a differing key's name folds onto lines this long ("distill_" "fraction")
TAGS_FOLDED = 6  # tags matter least: they fold first, as far as this
NAME_FOLDED = 10  # the name folds only when nothing else can give way
