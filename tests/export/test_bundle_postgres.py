"""Bundles between SQLite and a real PostgreSQL server (the distributed tests' throwaway one):
SQLite -> bundle -> PostgreSQL -> bundle -> SQLite keeps every row, ids included."""

from __future__ import annotations

from clitools import igx, igx_json
from export.runs_data import add_group, contents, fill_source, same_run, table_sizes


def test_sqlite_to_postgresql_and_back_keeps_every_row(homes, tmp_path, monkeypatch, pg_url):
    source = homes.use("source")
    fill_source(source)
    add_group(source, env="example_3", algo="ppo", seeds=[0], status="running")  # arrives lost
    to_server = tmp_path / "to-server.zip"
    assert igx("export", "bundle", str(to_server)).exit_code == 0

    monkeypatch.setenv("IGX_DATABASE_URL", pg_url)
    assert len(igx_json("import", str(to_server), "--json")["created"]) == 6
    from igx.runs.registry import Registry

    with Registry(pg_url) as server:
        on_server = contents(server)
        assert igx_json("import", str(to_server), "--json")["unchanged"] == sorted(on_server)
        assert table_sizes(server) == table_sizes(source) | {"events": table_sizes(source)["events"] + 6}
        assert server.get(sorted(on_server)[0]).id in on_server
        back = tmp_path / "from-server.zip"
        assert igx("export", "bundle", str(back)).exit_code == 0
    monkeypatch.delenv("IGX_DATABASE_URL")

    returned = homes.use("returned")
    assert len(igx_json("import", str(back), "--json")["created"]) == 6
    original, final = contents(source), contents(returned)
    for run_id, data in original.items():
        expected = on_server[run_id]
        same_run(expected, final[run_id], extra_events=1)  # the server's copy, plus one import line
        if data.row["status"] != "running":
            same_run(data, final[run_id], extra_events=2)
    lost = [d for d in final.values() if d.row["status"] == "lost"]
    assert len(lost) == 1 and lost[0].row["claim_token"] is None
