"""Tables of `igx compare` and `igx compare --claims`, rendered as Rich, Markdown, LaTeX or CSV.

A table is plain data (`TableModel`) first, so every format shows the same rows; each table's
caption names the bootstrap (level, resamples, seed) behind its intervals.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field

from igx.report import grid
from igx.report.stats import Bootstrap, Interval
from igx.report.summary import METRICS, Comparison

METRIC_TITLES = {"final_return": "final return", "auc": "AUC", "final_success": "final success"}


@dataclass
class TableModel:
    title: str
    columns: list[str]
    rows: list[list[str]] = field(default_factory=list)
    caption: str = ""
    sections: list[int] = field(default_factory=list)  # row indexes after which a rule is drawn


def fmt_interval(interval: Interval) -> str:
    return f"{interval.estimate:.3f} [{interval.low:.3f}, {interval.high:.3f}]"


def bootstrap_caption(bootstrap: Bootstrap) -> str:
    return (f"{bootstrap.level:.0%} CIs: stratified bootstrap over runs, "
            f"{bootstrap.resamples} resamples, seed {bootstrap.seed}")


def cells_caption(bootstrap: Bootstrap) -> str:
    return (f"{bootstrap.level:.0%} CIs of the mean over seeds: Student t with a skewness correction, "
            "standard error floored by the evaluation episodes' noise")


def cell_label(summary, several_groups: set[tuple[str, str]]) -> str:
    """The algorithm's paper name, with its group hash where one (env, algo) has several groups."""
    cell = summary.cell
    name = grid.algorithm_style(cell.algo).paper_name
    return f"{name} [group {cell.group}]" if (cell.env, cell.algo) in several_groups else name


def comparison_tables(comparison: Comparison) -> list[TableModel]:
    """The per-cell table, the aggregates, and ELF's probability of improvement. Final success is
    shown where ViZDoom (scored by it) is present; JSON and CSV always carry it, and the group."""
    caption = bootstrap_caption(comparison.bootstrap)
    pairs = [(s.cell.env, s.cell.algo) for s in comparison.summaries]
    several = {pair for pair in pairs if pairs.count(pair) > 1}
    metrics = [m for m in METRICS if m != "final_success"
               or any(grid.uses_success_rate(s.cell.env) for s in comparison.summaries)]
    cells = TableModel("environment x algorithm", ["env", "algo", "seeds", "frames",
                                                     *(METRIC_TITLES[m] for m in metrics)],
                       caption=cells_caption(comparison.bootstrap))
    for index, summary in enumerate(comparison.summaries):
        cell = summary.cell
        cells.rows.append([cell.env, cell_label(summary, several), str(cell.n_seeds), str(cell.last_frame),
                           *(fmt_interval(summary.interval(m)) for m in metrics)])
        following = comparison.summaries[index + 1:index + 2]
        if following and following[0].cell.env != cell.env:
            cells.sections.append(index)
    return [cells, *aggregate_tables(comparison, caption)]


def aggregate_tables(comparison: Comparison, caption: str) -> list[TableModel]:
    tables = []
    if comparison.aggregates:
        aggregates = TableModel("across environments (normalised final scores: return / V*_L, "
                                "ViZDoom success rate)",
                                ["algo", "tasks", "runs", "IQM", "optimality gap"], caption=caption)
        for row in comparison.aggregates:
            aggregates.rows.append([grid.algorithm_style(row.algo).paper_name, str(len(row.tasks)),
                                    str(row.runs), fmt_interval(row.iqm), fmt_interval(row.optimality_gap)])
        tables.append(aggregates)
    if comparison.improvements:
        improvement = TableModel("probability of improvement (Mann-Whitney U / n_x n_y, averaged "
                                 "over tasks)", ["P(X > Y)", "tasks", "estimate"], caption=caption)
        for row in comparison.improvements:
            names = (grid.algorithm_style(row.algo).paper_name, grid.algorithm_style(row.baseline).paper_name)
            improvement.rows.append([f"P({names[0]} > {names[1]})", str(len(row.tasks)),
                                     fmt_interval(row.probability)])
        tables.append(improvement)
    return tables


def tidy_rows(comparison: Comparison) -> list[dict]:
    """Long format for CSV: one row per (table, env, algo, baseline, metric) with its interval."""
    rows = []

    def add(table, env, algo, group, baseline, metric, interval, seeds, frames, tasks):
        rows.append({"table": table, "env": env, "algo": algo, "group": group, "baseline": baseline,
                     "metric": metric, "estimate": interval.estimate, "low": interval.low,
                     "high": interval.high, "level": interval.level, "seeds": seeds, "frames": frames,
                     "tasks": tasks, "resamples": interval.resamples, "bootstrap_seed": interval.seed})

    for summary in comparison.summaries:
        cell = summary.cell
        for metric in METRICS:
            add("cells", cell.env, cell.algo, cell.group, "", metric, summary.interval(metric),
                cell.n_seeds, cell.last_frame, 1)
    for row in comparison.aggregates:
        for metric, interval in (("iqm", row.iqm), ("optimality_gap", row.optimality_gap)):
            add("aggregates", "all", row.algo, "", "", metric, interval, row.runs, "", len(row.tasks))
    for row in comparison.improvements:
        add("improvements", "all", row.algo, "", row.baseline, "probability_of_improvement",
            row.probability, "", "", len(row.tasks))
    return rows


def render_csv(rows: list[dict]) -> str:
    if not rows:
        return ""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def render_markdown(tables: list[TableModel], notes: list[str]) -> str:
    parts = []
    for table in tables:
        lines = [f"### {table.title}", "", "| " + " | ".join(table.columns) + " |",
                 "|" + "|".join("---" for _ in table.columns) + "|"]
        lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in table.rows]
        if table.caption:
            lines += ["", f"*{table.caption}*"]
        parts.append("\n".join(lines))
    if notes:
        parts.append("\n".join(["Notes:", "", *(f"- {note}" for note in notes)]))
    return "\n\n".join(parts) + "\n"


LATEX_SPECIALS = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#",
                  "_": r"\_", "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\^{}",
                  "<": r"\textless{}", ">": r"\textgreater{}"}


def latex_escape(text: str) -> str:
    return "".join(LATEX_SPECIALS.get(char, char) for char in text)


def render_latex(tables: list[TableModel]) -> str:
    """One `table` environment per table (booktabs rules), caption with the bootstrap."""
    parts = []
    for table in tables:
        lines = [r"\begin{table}[ht]", r"\centering", r"\begin{tabular}{" + "l" * len(table.columns) + "}",
                 r"\toprule", " & ".join(latex_escape(c) for c in table.columns) + r" \\", r"\midrule"]
        for index, row in enumerate(table.rows):
            lines.append(" & ".join(latex_escape(cell) for cell in row) + r" \\")
            if index in table.sections:
                lines.append(r"\midrule")
        lines += [r"\bottomrule", r"\end{tabular}",
                  r"\caption{" + latex_escape(f"{table.title}. {table.caption}".strip()) + "}",
                  r"\end{table}"]
        parts.append("\n".join(lines))
    return "\n\n".join(parts) + "\n"


VERDICT_STYLES = {"supported": "green", "contradicted": "red", "inconclusive": "yellow",
                  "insufficient evidence": "dim"}


def verdict_style(text: str) -> str:
    """The colour of a verdict cell ('supported (reduced: 3 seeds)' too); '' for other cells."""
    return VERDICT_STYLES.get(text.split(" (", 1)[0], "")


def render_rich(tables: list[TableModel]) -> list:
    """Rich tables; cells are plain Text (a "[group ...]" label is no markup), verdicts coloured."""
    from rich.table import Table
    from rich.text import Text

    rendered = []
    for model in tables:
        table = Table(title=Text(model.title), caption=Text(model.caption), title_justify="left",
                      caption_justify="left")
        for column in model.columns:
            left = column in ("env", "algo", "group", "P(X > Y)", "claim", "statement", "comparison", "evidence", "basis")
            table.add_column(column, justify="left" if left else "right", overflow="fold")
        for index, row in enumerate(model.rows):
            table.add_row(*(Text(cell, style=verdict_style(cell)) for cell in row),
                          end_section=index in model.sections)
        rendered.append(table)
    return rendered
