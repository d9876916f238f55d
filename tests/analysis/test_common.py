"""The shared pieces of analysis/common: the console table and the findings' file guard."""

import json

from analysis.common.findings import earlier_text, from_results
from analysis.common.runner import print_table


def test_a_table_aligns_text_left_and_numbers_right_under_their_headers(capsys):
    print_table(
        [("map", "6s"), ("ratio", "7.2f"), ("n", "3d")], [("tank", 1.5, 4), ("6dof", 12.25, 10)]
    )
    assert capsys.readouterr().out.splitlines() == [
        "",
        "map      ratio   n",
        "tank      1.50   4",
        "6dof     12.25  10",
    ]


def test_a_findings_function_gets_its_files_or_gives_no_rows(tmp_path):
    @from_results("a.json", "b.json")
    def rows(results_dir, a, b):
        return [{"sum": a["x"] + b["x"]}]

    (tmp_path / "a.json").write_text(json.dumps({"x": 1}))
    assert rows(tmp_path) == []
    (tmp_path / "b.json").write_text(json.dumps({"x": 2}))
    assert rows(tmp_path) == [{"sum": 3}]


def test_the_earlier_worlds_text_is_empty_without_its_file_and_names_it_with(tmp_path):
    sources = []
    assert earlier_text(tmp_path, "a.json", sources, lambda old: f"; was {old['x']}") == ""
    assert sources == []
    (tmp_path / "earlier_world").mkdir()
    (tmp_path / "earlier_world" / "a.json").write_text(json.dumps({"x": 7}))
    assert earlier_text(tmp_path, "a.json", sources, lambda old: f"; was {old['x']}") == "; was 7"
    assert len(sources) == 1 and sources[0].endswith("earlier_world/a.json")
