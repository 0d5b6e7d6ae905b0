"""The fault suite's summary: each scenario records (scenario, tries, survived, notes), and the
table is printed once at the end of the session (`pytest -m faults`; the fast parts alone in the
default suite print theirs too).

A scenario records its row before it asserts, so a failure still shows in the table.
"""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from faults.harness import OVERRIDES, Twin, train_twin

_ROWS = pytest.StashKey[list]()


@dataclass(frozen=True)
class Row:
    scenario: str
    tries: int
    survived: int
    notes: str


class FaultTable:
    def __init__(self, rows: list[Row]):
        self.rows = rows

    def record(self, scenario: str, tries: int, survived: int, notes: str = "") -> None:
        """Add a row; rows of one scenario (a parametrized test) add up into one line."""
        for index, row in enumerate(self.rows):
            if row.scenario == scenario:
                self.rows[index] = Row(scenario, row.tries + tries, row.survived + survived, row.notes)
                return
        self.rows.append(Row(scenario, tries, survived, notes))


def pytest_configure(config):
    config.stash[_ROWS] = []


@pytest.fixture(scope="session")
def fault_table(request) -> FaultTable:
    return FaultTable(request.config.stash[_ROWS])


@pytest.fixture(scope="session")
def twin(tmp_path_factory) -> Twin:
    """The uninterrupted run every interrupted one must end identical to (CPU, seed 0)."""
    return train_twin(tmp_path_factory.mktemp("twin"), OVERRIDES)


def pytest_terminal_summary(terminalreporter, config):
    rows = config.stash.get(_ROWS, [])
    if not rows:
        return
    terminalreporter.section("igx fault summary")
    for line in summary_lines(rows):
        terminalreporter.write_line(line)


def summary_lines(rows: list[Row]) -> list[str]:
    header = Row("scenario", 0, 0, "notes")
    width = max(len(row.scenario) for row in [header, *rows])
    lines = [f"{'scenario':<{width}}  tries  survived  notes"]
    lines += [f"{r.scenario:<{width}}  {r.tries:>5}  {r.survived:>8}  {r.notes}" for r in rows]
    total_tries, total_survived = sum(r.tries for r in rows), sum(r.survived for r in rows)
    lines.append(f"{'total':<{width}}  {total_tries:>5}  {total_survived:>8}")
    return lines
