"""`igx tag` and `igx note` as a user types them, on a real registry: set, replace and remove tags,
append notes, find runs by tag, see both in `igx show` and `igx ls --json`; bad input is one line
with exit 2 and changes nothing; tagging a running run leaves its worker's claim alone."""

import sqlite3

import pytest

from clitools import dump, igx, igx_json
from igx.bench.registry_fill import add_run
from igx.runs.registry import Registry

FRAMES = [0, 2048]


@pytest.fixture
def three_runs(igx_home):
    with Registry() as registry:
        return [add_run(registry, env="example_1", algo="ppo", seed=seed, frames=FRAMES, returns=[0.2, 0.5]).id
                for seed in range(3)]


def test_tags_are_set_replaced_removed_and_listed(three_runs):
    first, second, third = three_runs
    result = igx("tag", first, second[:5], "baseline=yes", "lr=low")
    assert result.exit_code == 0, result.output
    assert f"{first}: baseline=yes lr=low" in result.output
    assert igx("tag", first, "lr=high").exit_code == 0  # a key set again takes the new value
    assert igx("tag", second, "--remove", "baseline").exit_code == 0
    by_id = {run["id"]: run for run in igx_json("ls", "--json")}
    assert by_id[first]["tags"] == {"baseline": "yes", "lr": "high"}
    assert by_id[second]["tags"] == {"lr": "low"}
    assert by_id[third]["tags"] == {} and by_id[third]["notes"] == []
    assert [r["id"] for r in igx_json("ls", "--json", "--tag", "baseline=yes")] == [first]
    assert igx("ls", "-q", "--tag", "lr=low").stdout.split() == [second]
    assert igx("ls", "-q", "--tag", "lr=high", "--tag", "baseline=yes").stdout.split() == [first]  # AND
    assert igx("ls", "-q", "--tag", "lr=low", "--tag", "baseline=yes").stdout.split() == []
    table = igx("ls").stdout
    assert "tags" in table and "baseline=yes lr=high" in table


def test_notes_are_appended_and_shown(three_runs):
    first = three_runs[0]
    assert igx("note", first[:4], "first try: lr too high").exit_code == 0
    assert igx("note", first, "second", "attempt", "[not markup]").exit_code == 0  # the rest of the line
    assert igx("tag", first, "purpose=check", "label=[red]x[/red]").exit_code == 0
    data = igx_json("show", first, "--json")
    assert [n["text"] for n in data["notes"]] == ["first try: lr too high", "second attempt [not markup]"]
    assert data["notes"][0]["at"].endswith("Z") and data["tags"] == {"purpose": "check", "label": "[red]x[/red]"}
    shown = igx("show", first).stdout
    assert "purpose=check" in shown and "notes (2)" in shown and "second attempt [not markup]" in shown
    assert "label=[red]x[/red]" in shown and "label=[red]x[/red]" in igx("ls").stdout  # shown as typed
    listed = {run["id"]: run for run in igx_json("ls", "--json")}
    assert [n["text"] for n in listed[first]["notes"]] == ["first try: lr too high", "second attempt [not markup]"]


@pytest.mark.parametrize("args, fragment", [
    (("tag", "{id}", "keyvalue"), "'keyvalue' is not key=value"),
    (("tag", "{id}"), "no tag given"),
    (("tag", "{id}", "a=1", "keyvalue"), "'keyvalue' is not key=value"),
    (("tag", "{id}", "=1"), "a tag key is 1 to 64 characters"),
    (("tag", "{id}", "key="), "has no value; remove a tag with `igx tag ID --remove key`"),
    (("tag", "{id}", "a=1", "--remove", "a"), "tag 'a' is both set and removed"),
    (("tag", "a=1"), "name the runs before their tags"),
    (("tag", "feedbeef", "a=1"), "no run with id or id prefix 'feedbeef'"),
    (("note", "{id}", "  "), "a note needs text"),
    (("ls", "--tag", "keyvalue"), "--tag 'keyvalue' is not key=value"),
    (("ls", "--tag", "a=1", "--tag", "a=2"), "a run has one value per tag key"),
])
def test_bad_tag_input_is_one_line_and_changes_nothing(three_runs, igx_home, args, fragment):
    before = dump(igx_home / "registry.db")
    result = igx(*(arg.format(id=three_runs[0]) for arg in args))
    assert result.exit_code == 2, result.output
    assert fragment in result.output and "Traceback" not in result.output
    assert len(result.output.strip().splitlines()) == 1
    assert dump(igx_home / "registry.db") == before


def test_tagging_a_running_run_leaves_its_claim_and_row_alone(igx_home):
    with Registry() as registry:
        run = add_run(registry, env="example_1", algo="ppo", seed=0, frames=[0], returns=[0.1], status="running")
        row_before = registry.get(run.id)
        assert igx("tag", run.id, "watch=yes").exit_code == 0
        assert igx("note", run.id, "looked at it while it ran").exit_code == 0
        row_after = registry.get(run.id)
        assert row_after == row_before  # status, claim token, heartbeat, updated_at: all as they were
        assert registry.heartbeat({run.id: run.claim_token}).gone == set()
        registry.add_metrics(run.id, [("loss/ppo_clip", 2048, -0.1)], claim=run.claim_token)
        registry.set_status(run.id, "finished", claim=run.claim_token)
        assert registry.tags_for([run.id]) == {run.id: {"watch": "yes"}}


def test_rm_deletes_a_runs_tags_and_notes(three_runs, igx_home):
    first = three_runs[0]
    assert igx("tag", first, "gone=soon").exit_code == 0 and igx("note", first, "bye").exit_code == 0
    assert igx("rm", "--yes", first).exit_code == 0
    with sqlite3.connect(igx_home / "registry.db") as conn:
        assert conn.execute("select count(*) from run_tags").fetchone() == (0,)
        assert conn.execute("select count(*) from run_annotations").fetchone() == (0,)


def test_filters_that_match_nothing_say_which(three_runs):
    for args, message in ((("--group", "abc"), "no runs match --group abc"),
                          (("--tag", "a=b"), "no runs match --tag a=b"),
                          (("--status", "failed", "--algo", "elf"), "no runs match --status failed --algo elf")):
        result = igx("ls", *args)
        assert result.exit_code == 0 and message in result.output and "igx run" not in result.output
        assert igx_json("ls", "--json", *args) == []
        assert igx("ls", "-q", *args).stdout == ""
    compared = igx("compare", "--group", "abc")
    assert compared.exit_code == 0 and "no runs match --group abc" in compared.output
    assert "no runs match --env late_explore" in igx("compare", "--env", "late_explore").output


def test_an_empty_registry_says_how_to_start(igx_home):
    for args in (("ls",), ("compare",)):
        result = igx(*args)
        assert result.exit_code == 0 and "no runs yet (start one with `igx run" in result.output


@pytest.mark.parametrize("args, flags", [
    (("ls", "--json", "-q"), "--json and --quiet"),
    (("compare", "--json", "--csv"), "--json and --csv"),
    (("compare", "--markdown", "--latex"), "--markdown and --latex"),
])
def test_conflicting_output_flags_are_refused_alike(three_runs, args, flags):
    result = igx(*args)
    assert result.exit_code == 2 and f"choose one output format, not {flags}" in result.output
