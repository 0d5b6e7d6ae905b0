"""`igx export bundle` / `igx import`: runs carried between SQLite registries, keeping their ids,
without duplicates, all or nothing; merged registries compare like one holding every run."""

from __future__ import annotations

import json
import math
import shutil
import zipfile

import pytest

from clitools import igx, igx_json
from export.runs_data import add_group, contents, fill_source, same_run, table_sizes, write_points
from igx.runs.records import Evaluation, NewRun, WorkerIdentity


def test_round_trip_keeps_ids_and_every_row_and_a_second_import_changes_nothing(homes, tmp_path):
    source = homes.use("source")
    fill_source(source)
    bundle = tmp_path / "runs.igx.zip"
    exported = igx("export", "bundle", str(bundle))
    assert exported.exit_code == 0, exported.output
    with zipfile.ZipFile(bundle) as archive:
        manifest = json.loads(archive.read("manifest.json"))
        assert manifest["format"] == "igx-bundle" and manifest["format_version"] == 1
        assert {name for name in archive.namelist()} == {"manifest.json", *(f"{t}.jsonl" for t in manifest["tables"])}
    assert manifest["tables"]["runs"]["rows"] == 5 and manifest["tables"]["metrics"]["rows"] == 3 * 4 * 3 + 3 * 3

    target = homes.use("target")
    first = igx_json("import", str(bundle), "--json")
    assert len(first["created"]) == 5 and first["extended"] == first["unchanged"] == []
    before, after = contents(source), contents(target)
    assert sorted(before) == sorted(after)  # same ids
    for run_id in before:
        same_run(before[run_id], after[run_id], extra_events=1)
        assert "imported from runs.igx.zip" in after[run_id].events[-1]["message"]
    sizes = table_sizes(target)
    again = igx_json("import", str(bundle), "--json")
    assert again["created"] == [] and sorted(again["unchanged"]) == sorted(before)
    assert table_sizes(target) == sizes and contents(target) == after
    tagged = next(run_id for run_id in sorted(before) if before[run_id].tags)
    target.set_tags([tagged], {"owner": "bob"})  # a person relabelled it here
    relabelled = igx("import", str(bundle))
    assert relabelled.exit_code == 0 and f"run {tagged}: kept this registry's value of tag 'owner'" in relabelled.stderr
    assert target.tags_for([tagged])[tagged]["owner"] == "bob"
    assert igx_json("ls", "--json", "--all") != [] and igx("compare", "--json").exit_code == 0


def test_a_running_run_arrives_lost_and_unclaimable_without_its_checkpoint(homes, tmp_path):
    source = homes.use("source")
    live = add_group(source, env="example_1", algo="ppo", seeds=[0], status="running")[0]  # this process owns it
    assert source.get(live).status == "running"
    bundle = tmp_path / "live.zip"
    assert igx("export", "bundle", str(bundle)).exit_code == 0
    target = homes.use("target")
    assert igx("import", str(bundle)).exit_code == 0
    run = target.get(live)
    assert run.status == "lost" and run.claim_token is None and run.checkpoint is None
    assert "was running on" in target.events(live)[-1].message and f"igx resume {live}" in target.events(live)[-1].message
    assert target.claim(WorkerIdentity.current()) == []  # no worker takes it unasked
    assert target.mark_lost() == [] and target.get(live).status == "lost"
    assert target.evaluations(live) == source.evaluations(live)
    assert source.get(live).status == "running"  # the source's attempt is untouched


def test_a_later_bundle_extends_the_runs_an_earlier_one_brought(homes, tmp_path):
    source = homes.use("source")
    run_id = add_group(source, env="example_1", algo="ppo", seeds=[0], points=3, status="running")[0]
    early, late = tmp_path / "early.zip", tmp_path / "late.zip"
    assert igx("export", "bundle", str(early)).exit_code == 0
    write_points(source, run_id, 0, range(3, 6), 2048)
    source.update_progress(run_id, frames=5 * 2048)
    source.set_status(run_id, "finished")
    assert igx("export", "bundle", str(late)).exit_code == 0

    target = homes.use("target")
    assert igx_json("import", str(early), "--json")["created"] == [run_id]
    assert target.get(run_id).status == "lost" and len(target.evaluations(run_id)) == 3
    assert igx_json("import", str(late), "--json")["extended"] == [run_id]
    assert target.get(run_id).status == "finished" and target.evaluations(run_id) == source.evaluations(run_id)
    assert target.metrics(run_id)[:3] != [] and len(target.metrics(run_id)) == len(source.metrics(run_id))
    sizes = table_sizes(target)
    for bundle in (late, early):  # the same bundle again, or an older one: nothing changes
        assert igx_json("import", str(bundle), "--json")["unchanged"] == [run_id]
        assert table_sizes(target) == sizes


def test_a_bundle_without_metrics_carries_the_evaluations_and_a_full_one_adds_the_metrics(homes, tmp_path):
    source = homes.use("source")
    run_id = add_group(source, env="example_1", algo="ppo", seeds=[0], points=3, status="finished")[0]
    assert source.metrics(run_id)  # a control: the source has metrics to leave out
    light, full = tmp_path / "light.zip", tmp_path / "full.zip"
    assert igx("export", "bundle", str(light), "--no-metrics").exit_code == 0
    assert igx("export", "bundle", str(full)).exit_code == 0
    with zipfile.ZipFile(light) as bundle:
        manifest = json.loads(bundle.read("manifest.json"))
        assert bundle.read("metrics.jsonl") == b""
    assert manifest["metrics"] is False and manifest["tables"]["metrics"]["rows"] == 0
    assert manifest["tables"]["evaluations"]["rows"] == 3

    target = homes.use("target")
    assert igx_json("import", str(light), "--json")["created"] == [run_id]
    assert target.evaluations(run_id) == source.evaluations(run_id) and target.metrics(run_id) == []
    assert target.get(run_id).status == "finished"
    assert igx_json("import", str(full), "--json")["extended"] == [run_id]
    assert metric_rows(target, run_id) == metric_rows(source, run_id)
    assert igx_json("import", str(light), "--json")["unchanged"] == [run_id]  # leaving out is not a conflict
    assert metric_rows(target, run_id) == metric_rows(source, run_id)


def metric_rows(registry, run_id: str) -> list[tuple]:
    """Comparable metric rows: a logged NaN (which equals nothing) as None."""
    return [(key, frames, None if math.isnan(value) else value) for key, frames, value in registry.metrics(run_id)]


def test_conflicts_and_damaged_bundles_are_refused_with_nothing_written(homes, tmp_path):
    source = homes.use("source")
    ids = add_group(source, env="example_1", algo="ppo", seeds=[0, 1], group="ab12")
    good = tmp_path / "good.zip"
    assert igx("export", "bundle", str(good)).exit_code == 0

    clash = homes.use("clash")  # the same (group, seed) trained here as another run
    other = clash.add_runs([NewRun("ab12", "ppo", "example_1", 1, 6144, {"seed": 1})])[0].id
    assert_refused(igx("import", str(good)), f"registry already holds as run {other}")
    assert table_sizes(clash)["runs"] == 1 and not (homes.path("clash") / "runs" / ids[0]).exists()

    target = homes.use("target")
    assert igx("import", str(good)).exit_code == 0
    sizes, held = table_sizes(target), contents(target)
    homes.use("source")
    source.add_evaluations(ids[1], [Evaluation(ids[1], 2048, 0.99, 0.0, 1.0, 1.0, 8)])  # a point rewritten
    changed = tmp_path / "changed.zip"
    assert igx("export", "bundle", str(changed)).exit_code == 0
    homes.use("target")
    assert_refused(igx("import", str(changed)), f"run {ids[1]}: the bundle's evaluation at 2048 frames differs")
    assert table_sizes(target) == sizes and contents(target) == held  # the first run was not written either

    for name, edit, message in damaged_bundles(good):
        broken = tmp_path / name
        rewrite(good, broken, edit)
        assert_refused(igx("import", str(broken)), message)
        assert table_sizes(target) == sizes
    (tmp_path / "text.zip").write_text("not a zip")
    assert_refused(igx("import", str(tmp_path / "text.zip")), "is not an igx bundle")
    assert_refused(igx("import", str(tmp_path / "absent.zip")), "no bundle at")


def damaged_bundles(good):
    def newer(files):
        manifest = json.loads(files["manifest.json"])
        files["manifest.json"] = json.dumps({**manifest, "format_version": 2}).encode()

    def unknown_column(files):
        lines = files["runs.jsonl"].decode().splitlines()
        files["runs.jsonl"] = ("\n".join([json.dumps({**json.loads(lines[0]), "colour": "red"}), *lines[1:]]) + "\n").encode()

    def orphan_points(files):
        files["evaluations.jsonl"] += (json.dumps({"run_id": "ffffffff", "frames": 0, "return_mean": 0, "return_std": 0,
                                                   "episode_length_mean": 1, "success_rate": 0, "episodes": 1}) + "\n").encode()

    def bad_time(files):
        files["events.jsonl"] = files["events.jsonl"].replace(b'Z"', b'"', 1)

    return [("newer.zip", newer, "format version 2; this igx reads version 1: upgrade igx"),
            ("column.zip", unknown_column, "runs.jsonl line 1: unknown field 'colour'"),
            ("orphan.zip", orphan_points, "evaluations.jsonl line 9: run ffffffff is not in runs.jsonl"),
            ("time.zip", bad_time, "events.jsonl line 1: at must be an ISO 8601 UTC time ending in Z")]


def rewrite(source, target, edit) -> None:
    with zipfile.ZipFile(source) as archive:
        files = {name: archive.read(name) for name in archive.namelist()}
    edit(files)
    with zipfile.ZipFile(target, "w") as archive:
        for name, data in files.items():
            archive.writestr(name, data)


def assert_refused(result, message: str) -> None:
    assert result.exit_code == 2, result.output
    assert message in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.output


def test_merging_two_machines_compares_like_one_registry_of_every_run(homes, tmp_path):
    union = homes.use("union")
    for env in ("example_1", "late_explore"):
        for algo in ("ppo", "bc"):
            add_group(union, env=env, algo=algo, seeds=range(4), points=6)
    union.close()
    everything = sorted(union.list_run_ids(limit=None))
    for machine, keep in (("machine_a", everything[::2]), ("machine_b", everything[1::2])):
        shutil.copytree(homes.path("union"), homes.path(machine))  # one machine's share of the runs
        registry = homes.open(machine)
        registry.delete_runs([run_id for run_id in everything if run_id not in keep])
        homes.use(machine)
        assert igx("export", "bundle", str(tmp_path / f"{machine}.zip")).exit_code == 0
    homes.use("merged")
    for machine in ("machine_a", "machine_b"):
        assert igx("import", str(tmp_path / f"{machine}.zip")).exit_code == 0
    merged = igx_json("compare", "--json", "--resamples", "200")
    homes.use("union")
    assert merged == igx_json("compare", "--json", "--resamples", "200")
    assert len(merged["cells"]) == 4 and all(cell["n_seeds"] == 4 for cell in merged["cells"])
    assert not math.isnan(merged["cells"][0]["final_return"]["estimate"])


def test_an_unwritable_export_path_says_why_and_what_is_valid(tmp_path):
    from igx.errors import ConfigError
    from igx.export import writable_file

    with pytest.raises(ConfigError, match="its directory does not exist; give a file path in an existing directory"):
        writable_file(tmp_path / "missing" / "runs.zip", "bundle")
    (tmp_path / "runs.csv").mkdir()
    with pytest.raises(ConfigError, match=r"cannot write curves .*runs.csv: it is a directory; give a file path"):
        writable_file(tmp_path / "runs.csv", "curves")
    assert writable_file(tmp_path / "runs.zip", "bundle") == tmp_path / "runs.zip"
