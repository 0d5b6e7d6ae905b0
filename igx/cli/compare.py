"""`igx compare`: tables, Figure 2 and the paper's claims, from whatever the registry holds.

Reads the registry only; never imports torch (igx.report needs none).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from igx.cli import output
from igx.cli.choices import complete_algorithm, complete_environment, complete_group
from igx.errors import ConfigError

FORMATS = ("json", "csv", "markdown", "latex")


def resolve_envs(names: list[str] | None) -> list[str] | None:
    """Canonical environment ids; the ViZDoom rooms of Figure 2 are accepted before they exist."""
    if not names:
        return None
    import environments
    from igx.report import grid

    rooms = dict(grid.VIZDOOM_ROOMS)
    resolved = []
    for name in names:
        if name.strip().lower() in rooms:
            resolved.append(name.strip().lower())
            continue
        try:
            resolved.append(environments.resolve_env_id(name))
        except environments.UnknownEnvironment as exc:
            unbuilt = [room for room in rooms if room not in exc.valid_ids]  # the catalog lists built ones
            raise ConfigError(f"{exc}" + (f" (or a ViZDoom room: {', '.join(unbuilt)})" if unbuilt else "")) from None
    return resolved


def resolve_algos(names: list[str] | None) -> list[str] | None:
    """Canonical algorithm ids: the Figure-2 grid and its extras, or any alias `igx algos` knows."""
    if not names:
        return None
    from igx.report import grid

    known = [style.id for style in (*grid.FIGURE2_ALGORITHMS, *grid.EXTRA_ALGORITHMS)]
    resolved = []
    for name in names:
        key = name.strip().lower()
        if key in known:
            resolved.append(key)
            continue
        from igx.agents import spec
        from igx.cli.choices import did_you_mean, resolve_algorithm

        try:
            resolved.append(resolve_algorithm(key))
        except ConfigError:
            hint = did_you_mean(key, [*known, *spec.lookup_table()])
            raise ConfigError(f"unknown algorithm {name!r}{hint}; valid: {', '.join(known)}") from None
    return resolved


def chosen_format(as_json: bool, as_csv: bool, as_markdown: bool, as_latex: bool) -> str | None:
    flags = {f"--{name}": given for name, given in zip(FORMATS, (as_json, as_csv, as_markdown, as_latex))}
    chosen = output.one_output_format(flags)
    return None if chosen is None else chosen.removeprefix("--")


def resolve_groups(registry, prefixes: list[str] | None) -> tuple[list[str] | None, list[str]]:
    """Full group hashes for hashes or unique prefixes (ConfigError naming an ambiguous one's
    candidates), and the `--group X` filters that match no group: those stay as typed in the
    list, where they select nothing."""
    if not prefixes:
        return None, []
    found = {prefix: registry.resolve_group(prefix) for prefix in dict.fromkeys(prefixes)}
    unmatched = [f"--group {prefix}" for prefix, group in found.items() if group is None]
    return list(dict.fromkeys(group or prefix for prefix, group in found.items())), unmatched


def check_gates(min_seeds: int, min_frames_fraction: float) -> None:
    if min_seeds < 2:
        raise ConfigError(f"--min-seeds must be at least 2 (an interval over seeds needs two), got {min_seeds}")
    if not 0.0 <= min_frames_fraction <= 1.0:
        raise ConfigError(f"--min-frames-fraction must lie in [0, 1] (a share of the paper's frames per run), "
                          f"got {min_frames_fraction}")


def default_configuration(algo: str, env: str) -> dict:
    """igx's default configuration of (algo, env), {} where either is unknown to this build
    (igx.agents.config needs no torch; igx.report never imports igx.agents, so it is passed in)."""
    import environments
    from igx.agents import config, spec

    try:
        return config.defaults_for(spec.get_algorithm(algo), environments.get_env_info(env).family)
    except (KeyError, environments.UnknownEnvironment):
        return {}


def check_options(figure: int | None, claims: bool, band: str, resamples: int, frames_at: int | None) -> None:
    if figure is not None and figure != 2:
        raise ConfigError(f"--figure {figure}: igx draws the paper's Figure 2 only (--figure 2)")
    if figure is not None and claims:
        raise ConfigError("--figure and --claims are separate reports: choose one")
    from igx.report.figure import BANDS

    if band not in BANDS:
        raise ConfigError(f"--band {band!r}: one of {', '.join(BANDS)}")
    if resamples < 1:
        raise ConfigError(f"--resamples must be at least 1, got {resamples}")
    if frames_at is not None and frames_at < 1:
        raise ConfigError(f"--frames-at must be at least 1, got {frames_at}")


def compare_command(
    figure: Optional[int] = typer.Option(None, "--figure", help="Draw the paper's Figure N (2: every environment x algorithm) as PNG and PDF instead of printing tables."),
    claims: bool = typer.Option(False, "--claims", help="Evaluate every claim of the paper (S1-S4, M1-M10, V1-V2, G1-G2) against the registry."),
    band: str = typer.Option("ci", "--band", help="Figure band: 'ci' (95% bootstrap CI of the mean over seeds) or 'std' (the paper's +/- population std)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Where to save the figure (PNG and PDF; a .png/.pdf suffix or a directory); default $IGX_HOME/figures/figure2."),
    envs: Optional[list[str]] = typer.Option(None, "--env", autocompletion=complete_environment, help="Only this environment (repeatable)."),
    algos: Optional[list[str]] = typer.Option(None, "--algo", autocompletion=complete_algorithm, help="Only this algorithm (repeatable)."),
    groups: Optional[list[str]] = typer.Option(None, "--group", autocompletion=complete_group, help="Only this configuration group (its hash or a unique prefix, see `igx ls`; repeatable). Naming groups lets claims compare non-default configurations."),
    frames_at: Optional[int] = typer.Option(None, "--frames-at", help="Use only evaluation points at frames <= N."),
    include_running: bool = typer.Option(False, "--include-running", help="Count running, interrupted and lost runs too (their points so far); default: finished runs only."),
    min_seeds: int = typer.Option(3, "--min-seeds", help="Claims: seeds every compared cell needs for a verdict (else 'insufficient evidence')."),
    min_frames_fraction: float = typer.Option(0.5, "--min-frames-fraction", help="Claims: share of the paper's frames per run every compared cell needs (2^20 Minigrid, 2^21 ViZDoom, 2^17 Section 4)."),
    resamples: int = typer.Option(2000, "--resamples", help="Bootstrap resamples for the aggregates and figure bands."),
    bootstrap_seed: int = typer.Option(0, "--bootstrap-seed", help="Seed of the bootstrap (intervals are reproducible for a given seed)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
    as_csv: bool = typer.Option(False, "--csv", help="Print CSV (long format: one row per estimate)."),
    as_markdown: bool = typer.Option(False, "--markdown", help="Print Markdown tables."),
    as_latex: bool = typer.Option(False, "--latex", help="Print LaTeX tables (booktabs)."),
) -> None:
    """Compare algorithms across seeds: final return and AUC with 95% CIs, IQM, optimality gap,
    probability of improvement; or draw Figure 2 (--figure 2); or judge the paper's claims (--claims).

    A claim is judged only on enough evidence (--min-seeds, --min-frames-fraction, igx's default
    configuration unless --group names the groups, comparable cells); otherwise it reads
    'insufficient evidence' with the `igx run` lines that would decide it. Verdicts below the
    paper's full protocol say so: 'supported (reduced: 3 seeds)'.

    Several configuration groups of one environment x algorithm get a column per differing key."""
    check_options(figure, claims, band, resamples, frames_at)
    check_gates(min_seeds, min_frames_fraction)
    fmt = chosen_format(as_json, as_csv, as_markdown, as_latex)
    from igx.cli.listing import open_registry_for_reading
    from igx.report.pipeline import Query
    from igx.report.evidence import Gates
    from igx.report.stats import Bootstrap

    env_ids, algo_ids = resolve_envs(envs), resolve_algos(algos)
    registry = open_registry_for_reading()
    group_hashes, unmatched = resolve_groups(registry, groups)
    if len(unmatched) < len(group_hashes or []):  # some named groups exist: say which do not
        for filter_text in unmatched:
            output.notice(output.no_runs_message([filter_text]))
    query = Query(env_ids, algo_ids, group_hashes, include_running, frames_at, default_configuration)
    filters = output.typed_filters([("--env", envs), ("--algo", algos), ("--group", groups),
                                    ("--frames-at", frames_at)])
    bootstrap = Bootstrap(resamples=resamples, seed=bootstrap_seed)
    if figure is not None:
        if fmt not in (None, "json"):
            raise ConfigError(f"--figure writes PNG and PDF; --{fmt} applies to tables (use --json or nothing)")
        draw_figure(registry, query, band, bootstrap, out, fmt)
    elif claims:
        from igx.report.pipeline import judge_claims

        print_claims(judge_claims(registry, query, bootstrap, Gates(min_seeds, min_frames_fraction)), fmt)
    else:
        from igx.report.pipeline import compare

        comparison = compare(registry, query, bootstrap)
        print_comparison(comparison, fmt, lambda: nothing_to_compare(registry, filters, include_running))


def draw_figure(registry, query, band: str, bootstrap, out: Path | None, fmt: str | None) -> None:
    from igx.report.pipeline import figure2
    from igx.report.summary import bootstrap_json
    from igx.runs import paths

    result = figure2(registry, query, band=band, bootstrap=bootstrap, out=out, home=paths.igx_home())
    commands = [annotate_command(line) for line in result.commands]
    if fmt == "json":
        output.print_json({**result.to_json(), "commands": commands, "band": band,
                           "bootstrap": bootstrap_json(bootstrap)})
        return
    for path in result.paths:
        output.stdout.print(str(path), highlight=False, markup=False, soft_wrap=True)
    for note in result.notes:
        output.notice(note)  # shown literally: "[group abc]" is no markup
    if commands:
        output.stdout.print("# igx run lines that would fill the grid's gaps:", highlight=False, markup=False)
        for line in commands:
            output.stdout.print(line, highlight=False, markup=False, soft_wrap=True)


def annotate_command(line: str) -> str:
    """Mark `igx run` lines whose algorithm this build cannot train yet (igx.agents.spec is data)."""
    from igx.agents import spec

    algo = line.split("--algo ", 1)[1].split()[0]
    return line if algo in spec.algorithm_ids() else f"{line}  # {algo}: not in this build yet"


def print_tables(tables, notes: list[str], fmt: str | None, rows_for_csv) -> None:
    """Tables in the chosen format on stdout; notes inside Rich and Markdown output, on stderr
    where they would break the format (CSV, LaTeX)."""
    import sys

    from igx.report import tables as render

    if fmt is None:
        for table in render.render_rich(tables):
            output.stdout.print(table)
        for note in notes:
            output.stdout.print(f"note: {note}", style="dim", markup=False, highlight=False)
        return
    if fmt == "markdown":
        sys.stdout.write(render.render_markdown(tables, notes))
        return
    sys.stdout.write(render.render_csv(rows_for_csv()) if fmt == "csv" else render.render_latex(tables))
    for note in notes:
        output.notice(note)  # shown literally: "[group abc]" is no markup


def nothing_to_compare(registry, filters: list[str], include_running: bool) -> str:
    """Why the comparison is empty: the filters matched nothing, only unfinished runs exist, or
    there are no runs at all."""
    if filters:
        return output.no_runs_message(filters)
    if not include_running and registry.list_run_ids(limit=1):
        return "no finished runs to compare (--include-running counts running, interrupted and lost runs too)"
    return output.no_runs_message([])


def print_comparison(comparison, fmt: str | None, why_empty) -> None:
    from igx.report import tables

    if fmt == "json":
        output.print_json(comparison.to_json())
        return
    if not comparison.summaries:
        output.notice(why_empty())
    shown = with_differing_columns(tables.comparison_tables(comparison), comparison) if comparison.summaries else []
    print_tables(shown, comparison.notes, fmt, lambda: tables.tidy_rows(comparison))


def with_differing_columns(models, comparison):
    """The per-cell table (the first) gains a column per configuration key that differs between
    the groups of one environment x algorithm, after the algorithm; the others are unchanged."""
    cells = [summary.cell for summary in comparison.summaries]
    keys = output.differing_config_keys([((c.env, c.algo), c.group, c.config) for c in cells])
    if not keys or not models:
        return models
    first = models[0]
    at = first.columns.index("algo") + 1
    first.columns[at:at] = keys
    for row, cell in zip(first.rows, cells):
        row[at:at] = [output.fmt_config_value(cell.config.get(key)) for key in keys]
    return models


def print_claims(report, fmt: str | None) -> None:
    from igx.report import claim_tables

    if fmt == "json":
        output.print_json(report.to_json())
        return
    notes = [*report.notes, *claim_tables.claims_warnings(report)]
    print_tables(claim_tables.claims_tables(report), notes, fmt, lambda: claim_tables.claims_rows(report))
    print_commands(claim_tables.claims_commands(report), fmt)


def print_commands(commands: list[str], fmt: str | None) -> None:
    """The `igx run` lines that would decide the insufficient claims, one per line: after the
    tables on stdout, on stderr where stdout is CSV or LaTeX."""
    if not commands:
        return
    head = "# igx run lines that would give the insufficient claims enough evidence:"
    if fmt in ("csv", "latex"):
        for line in (head, *commands):
            output.notice(line)
        return
    lines = [head, *commands] if fmt is None else ["", "```bash", head, *commands, "```"]
    for line in lines:
        output.stdout.print(line, highlight=False, markup=False, soft_wrap=True)
