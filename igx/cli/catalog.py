"""`igx envs` and `igx algos`: the environments and the algorithm table (no torch)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich.markup import escape
from rich.table import Table

from igx.cli import output
from igx.cli.choices import complete_environment

envs_app = typer.Typer(help="The paper's environments with their exact reference values.", invoke_without_command=True,
                       no_args_is_help=False)


def env_json(info) -> dict:
    return {
        "id": info.id,
        "paper_name": info.paper_name,
        "gym_id": info.gym_id,
        "family": info.family,
        "size": info.size,
        "max_steps": info.max_steps,
        "num_actions": info.num_actions,
        "v_expert": info.v_expert,
        "v_agent_optimal": info.v_agent_optimal,
        "gap": info.gap,
        "expert_success_rate": info.expert_success_rate,
        "aliases": list(info.aliases),
    }


def fmt_value(value: float | None) -> str:
    return "-" if value is None else f"{value:.4f}"


@envs_app.callback()
def envs_command(ctx: typer.Context, as_json: bool = typer.Option(False, "--json", help="Print a JSON list.")) -> None:
    """List every environment: id, paper name, gymnasium id, size, max_steps, V_E, V*_L and the gap.

    V*_L is the agent-optimal upper bound (full memory): the best return of a learner that
    remembers everything it saw; exact on the graph examples.
    """
    if ctx.invoked_subcommand is not None:
        return
    import environments

    infos = environments.list_envs()
    if as_json:
        output.print_json([env_json(i) for i in infos])
        return
    output.stdout.print(environments_table(infos))
    output.stdout.print("ViZDoom rooms have no exact values: the expert's measured success rate "
                        "is their reference (`igx envs --json`: expert_success_rate).", highlight=False)


def environments_table(infos) -> Table:
    """Readable in 80 columns: the gymnasium id sits under the igx id and the family under the
    paper name, so no column needs to be cut."""
    table = Table(title="environments (V*_L: agent-optimal upper bound, full memory)", title_justify="left",
                  box=None, pad_edge=False, header_style="bold underline")
    for column in ("id / gym id", "paper name", "size", "max steps", "V_E", "V*_L", "gap"):
        numeric = column in ("max steps", "V_E", "V*_L", "gap")
        # ids and values are single words: the paper name and size wrap instead
        table.add_column(column, justify="right" if numeric else "left",
                         no_wrap=column in ("id / gym id", "V_E", "V*_L", "gap"),
                         max_width={"paper name": 11, "size": 10}.get(column))
    for i in infos:
        table.add_row(f"[bold]{escape(i.id)}[/bold]\n[dim]{escape(i.gym_id)}[/dim]",
                      f"{escape(i.paper_name)}\n[dim]({escape(i.family)})[/dim]", escape(str(i.size)),
                      str(i.max_steps), fmt_value(i.v_expert), fmt_value(i.v_agent_optimal), fmt_value(i.gap))
    return table


@envs_app.command("show")
def envs_show(
    env: str = typer.Argument(..., autocompletion=complete_environment, help="Environment id (e.g. late_explore)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Where to write the PNG (default $IGX_HOME/figures/<id>.png)."),
) -> None:
    """Print the map as text and its expert path, and write a picture of it (PNG)."""
    from igx.cli.choices import resolve_environment
    from igx.runs import paths

    env_id, family = resolve_environment(env)
    figures = paths.ensure_dir(paths.igx_home() / "figures", what="figures directory") if out is None else None
    SHOW_BY_FAMILY[family](env_id, out or figures / f"{env_id}.png")


def show_minigrid(env_id: str, target: Path) -> None:
    from environments.minigrid import render

    output.stdout.print(render.map_text(env_id), highlight=False, markup=False)
    for colour in ("red", "blue"):
        output.stdout.print(f"expert path, goal {colour}: {render.expert_path_text(env_id, colour)}",
                            highlight=False, markup=False)
    render.save_map_png(env_id, target)
    output.stdout.print(f"picture: {target}", highlight=False, markup=False)


def show_graph(env_id: str, target: Path) -> None:
    """The graph as text (the examples are tiny; no picture)."""
    import environments
    from environments.graph.examples import get_example

    example, info = get_example(env_id), environments.get_env_info(env_id)
    names = example.node_names
    plain = dict(highlight=False, markup=False)  # "-> [0: B, 1: C]" is text, not markup
    output.stdout.print(f"{info.paper_name}: start at {names[0]}, hidden X uniform in {{0, 1}}", **plain)
    for node, successors in enumerate(example.successors):
        if successors:
            targets = ", ".join(f"{i}: {names[s]}" for i, s in enumerate(successors))
            output.stdout.print(f"  {names[node]} -> [{targets}]", **plain)
    pays = ", ".join(f"{names[t]} pays when X={x}" for x, t in enumerate(example.paying_terminal))
    reveals = ", ".join(names[n] for n in sorted(example.revealing_nodes))
    output.stdout.print(f"  terminals: {pays}; X is revealed at {reveals}", **plain)
    output.stdout.print(f"  V_E = {info.v_expert:.4f}, V*_L = {info.v_agent_optimal:.4f} (exact)", **plain)


def show_vizdoom(env_id: str, target: Path) -> None:
    from environments.vizdoom import render

    first_person = target.with_name(target.stem + "-first-person.png")
    render.save_map_png(env_id, target)
    render.save_first_person_png(env_id, first_person)
    output.stdout.print("72 steps at frame skip 8; actions forward, turn left, turn right, use; +2 exit, -2 death "
                        "(one hit kills), 0 timeout, -0.001 per step plus an exploration bonus, -0.05 early stop",
                        highlight=False)
    output.stdout.print(f"map: {target}", highlight=False, markup=False)
    output.stdout.print(f"first-person frame: {first_person}", highlight=False, markup=False)


SHOW_BY_FAMILY = {"minigrid": show_minigrid, "graph": show_graph, "vizdoom": show_vizdoom}


def algos_command(as_json: bool = typer.Option(False, "--json", help="Print the table as JSON.")) -> None:
    """The algorithm table: streams, data policies, loss and reward terms with coefficients."""
    from igx.agents import spec

    rows = [spec.describe(a) for a in spec.ALGORITHMS]
    if as_json:
        output.print_json(rows)
        return
    output.stdout.print(algorithms_table(rows))
    for row in rows:  # the notes say what each row does and where it departs from the original
        terms = {t["coef"] for s in row["streams"] for t in (*s["losses"], *s["rewards"])}
        others = {k: v for k, v in row["coefficients"].items() if k not in terms}
        extra = " (also " + ", ".join(f"{k}={v:g}" for k, v in others.items()) + ")" if others else ""
        aliases = f" (also {', '.join(row['aliases'])})" if row["aliases"] else ""
        output.stdout.print(f"[bold]{escape(row['id'])}[/bold]{escape(aliases)}: {escape(row['notes'] + extra)}",
                            highlight=False)


def algorithms_table(rows: list[dict]) -> Table:
    """One row per stream, readable in 80 columns: an algorithm's id and paper name share a column,
    its loss and reward terms another (the longest term still fits whole)."""
    table = Table(title="algorithms (override any coefficient with --set name=value)", title_justify="left",
                  show_lines=True)
    # the longest id is 19 characters: the paper name wraps below it, leaving the terms room
    table.add_column("algorithm", max_width=22)
    table.add_column("stream")
    table.add_column("terms")
    for row in rows:
        for index, stream in enumerate(row["streams"]):
            table.add_row(algorithm_cell(row) if index == 0 else "", stream_cell(stream), terms_cell(stream))
    return table


def algorithm_cell(row: dict) -> str:
    return f"[bold]{escape(row['id'])}[/bold]\n{escape(row['paper_name'])}"  # aliases: in the notes below


def stream_cell(stream: dict) -> str:
    start, end = stream["window"]
    return f"{escape(stream['name'])}\ndata: {escape(stream['data_policy'])}\nwindow {start:g}-{end:g}"


def terms_cell(stream: dict) -> str:
    """'loss' then its terms, 'reward' then its terms: coef=value x term (weight)."""
    lines = ["loss"]
    for t in stream["losses"]:
        weight = f" ({t['weight']} weight)" if t["weight"] else ""
        lines.append(f"  {t['coef']}={t['value']:g} x {t['term']}{weight}")
    lines.append("reward" if stream["rewards"] else "reward -")
    lines += [f"  {t['coef']}={t['value']:g} x {t['term']}" for t in stream["rewards"]]
    return escape("\n".join(lines))
