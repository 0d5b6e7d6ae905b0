"""The claims report as tables: one row per claim, then one row per comparison behind it."""

from __future__ import annotations

from igx.report.claims import ClaimResult, ClaimsReport
from igx.report.tables import TableModel, bootstrap_caption, fmt_interval
from igx.report.verdicts import VERDICTS, PartResult


def basis(result: ClaimResult) -> str:
    """'3 supported, 1 no data; 10 seeds, 1048576 frames' (fewest seeds and frames it rests on)."""
    counts = result.counts()
    tally = ", ".join(f"{counts[v]} {v}" for v in VERDICTS if v in counts) or "nothing to compare"
    cells = [c for part in result.parts for c in part.cells]
    if not cells:
        return tally
    seeds = min(c["seeds"] for c in cells)
    frames = min(c["frames"] for c in cells)
    return f"{tally}; at least {seeds} seeds and {frames} frames per run"


def runs_text(part: PartResult) -> str:
    shown = [f"{c['algo']} on {c['env']}: {c['seeds']} seeds, {c['frames']} frames (group {c['group']})"
             for c in part.cells]
    shown += [f"no runs of {missing}" for missing in part.missing]
    return "; ".join(shown)


def claims_tables(report: ClaimsReport) -> list[TableModel]:
    caption = bootstrap_caption(report.bootstrap)
    summary = TableModel("the paper's claims", ["claim", "verdict", "statement", "basis"], caption=caption)
    details = TableModel("comparisons behind each claim",
                         ["claim", "comparison", "estimate [CI]", "threshold", "verdict", "evidence"], caption=caption)
    for index, result in enumerate(report.results):
        summary.rows.append([result.id, result.verdict, result.text, basis(result)])
        for part in result.parts:
            estimate = "-" if part.interval is None else fmt_interval(part.interval)
            threshold = "-" if part.threshold is None else f"{part.threshold:.4g}"
            details.rows.append([result.id, part.text, estimate, threshold, part.verdict, runs_text(part)])
        if result.parts and index < len(report.results) - 1:
            details.sections.append(len(details.rows) - 1)
    return [summary, details]


def claims_rows(report: ClaimsReport) -> list[dict]:
    """Long format for CSV: one row per comparison with its claim's verdict."""
    rows = []
    for result in report.results:
        for part in result.parts:
            interval = part.interval
            rows.append({"claim": result.id, "claim_verdict": result.verdict, "comparison": part.text,
                         "verdict": part.verdict,
                         "estimate": None if interval is None else interval.estimate,
                         "low": None if interval is None else interval.low,
                         "high": None if interval is None else interval.high,
                         "threshold": part.threshold, "runs": runs_text(part),
                         "resamples": report.bootstrap.resamples, "bootstrap_seed": report.bootstrap.seed})
    return rows


def claims_warnings(report: ClaimsReport) -> list[str]:
    return [f"{result.id}: {warning}" for result in report.results for warning in result.warnings]
