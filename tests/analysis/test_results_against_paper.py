"""README's "Results against the paper" is what the committed JSON says (analysis/results_against_paper.py)."""

import json
import shutil
import sys
import types

import pytest

from analysis import results_against_paper as rap

ROW = {
    "section": "5.4 / Fig. 8",
    "paper": "all 100 starts converge",
    "ours": "27 %",
    "verdict": "differs",
    "why": "a second basin",
    "sources": ["analysis/results/fig8_sysid_robustness.json"],
}


def _module(monkeypatch, name, rows):
    module = types.ModuleType(name)
    module.findings = lambda results_dir: [dict(r) for r in rows]
    monkeypatch.setitem(sys.modules, name, module)
    return name


def test_readme_holds_what_the_committed_json_says():
    diff = rap.check()
    assert diff == [], (
        "README out of date; run python -m analysis.results_against_paper\n" + "\n".join(diff[:40])
    )


def test_every_findings_module_is_collected_and_every_source_exists():
    modules = rap.finding_modules()
    assert "analysis.findings_objects" in modules and "analysis.findings_models" in modules
    rows = rap.collect()
    for row in rows:
        for source in row["sources"]:
            assert (rap.ROOT / source).is_file()
        assert row["verdict"] in rap.VERDICTS


def test_rows_sort_by_section_number_and_pipes_are_escaped(monkeypatch):
    rows = [
        ROW | {"section": "§6 (beyond)"},
        ROW | {"section": "5.10 / Fig. 30", "ours": "a | b"},
        ROW | {"section": "5.9 / Fig. 3"},
        ROW | {"section": "3.1 / Fig. 3"},
    ]
    got = rap.collect(modules=[_module(monkeypatch, "fake_findings_a", rows)])
    assert [r["section"] for r in got] == [
        "3.1 / Fig. 3",
        "5.9 / Fig. 3",
        "5.10 / Fig. 30",
        "§6 (beyond)",
    ]
    text = rap.render(got)
    assert "a \\| b" in text
    assert sum(line.startswith("|") for line in text.splitlines()) == 2 + len(rows)  # header, rule


def test_a_fallback_row_gives_way_to_the_owner(monkeypatch):
    fallback = _module(monkeypatch, "fake_fallback", [ROW | {"ours": "stand-in", "fallback": True}])
    owner = _module(
        monkeypatch, "fake_owner", [ROW | {"section": "5.4 / Fig. 8 (robustness)", "ours": "owner"}]
    )
    assert [r["ours"] for r in rap.collect(modules=[fallback])] == ["stand-in"]
    assert [r["ours"] for r in rap.collect(modules=[fallback, owner])] == ["owner"]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"verdict": "maybe"}, "verdict 'maybe'"),
        ({"sources": ["analysis/results/no_such.json"]}, "no_such.json' does not exist"),
        ({"sources": "analysis/results/fig8_sysid_robustness.json"}, "non-empty list"),
        ({"why": ""}, "'why' must be a non-empty string"),
    ],
)
def test_malformed_rows_are_named(monkeypatch, change, message):
    name = _module(monkeypatch, "fake_bad", [ROW | change])
    with pytest.raises(rap.FindingError, match="fake_bad") as error:
        rap.collect(modules=[name])
    assert message in str(error.value)


def test_a_missing_key_is_named(monkeypatch):
    row = {k: v for k, v in ROW.items() if k != "why"}
    with pytest.raises(rap.FindingError, match="lacks key 'why'"):
        rap.collect(modules=[_module(monkeypatch, "fake_missing", [row])])


def test_readme_without_markers_is_an_error():
    with pytest.raises(rap.FindingError, match="markers"):
        rap.replace_section("# no markers here\n", "x")
    text = f"a\n{rap.BEGIN}\nold\n{rap.END}\nb\n"
    assert rap.replace_section(text, "new\n") == f"a\n{rap.BEGIN}\nnew\n{rap.END}\nb\n"


def test_numbers_are_read_from_the_json_not_typed_in(tmp_path):
    """Changing one number in a copy of the results changes the rendered table, and --out writes
    the section next to that run's JSON, leaving README alone."""
    for name in ("detumble.json", "faults.json", "fig21_slower.json"):
        shutil.copy(rap.RESULTS / name, tmp_path / name)
    data = json.loads((tmp_path / "detumble.json").read_text())
    data["summary"]["6_sources"]["time_to_90_percent_s"]["mean"] = 98.76
    (tmp_path / "detumble.json").write_text(json.dumps(data))
    rows = rap.collect(tmp_path, modules=["analysis.findings_objects"])
    detumble = next(r for r in rows if "detumbling" in r["section"])
    assert "98.8 s (6 sources)" in detumble["ours"]
    assert {r["section"].split(" ")[0] for r in rows} == {"5.8", "§6", "beyond"}  # the rest absent
    readme_before = rap.README.read_text()
    assert rap.main(["--out", str(tmp_path)]) == 0
    assert "98.8 s" in (tmp_path / "results_against_paper.md").read_text()
    assert rap.README.read_text() == readme_before


def test_check_fails_on_a_stale_readme(tmp_path, capsys):
    readme = tmp_path / "README.md"
    readme.write_text(f"x\n{rap.BEGIN}\n| stale |\n{rap.END}\n")
    assert rap.main(["--check", "--readme", str(readme)]) == 1
    assert rap.main(["--readme", str(readme)]) == 0
    assert rap.main(["--check", "--readme", str(readme)]) == 0


def test_reproduce_renders_the_table_last(tmp_path):
    from analysis import reproduce

    assert reproduce.NAMES[-1] == "results_against_paper"
    shutil.copy(rap.RESULTS / "detumble.json", tmp_path / "detumble.json")
    assert reproduce.main(["--only", "results_against_paper", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "results_against_paper.md").read_text()
    assert "detumbling" in text and "| 5.2" not in text


def test_fig6_reads_the_exact_world_run_with_the_most_poses(tmp_path):
    """A partial exact-world run outranks a complete fea one; the row says how many poses."""
    fea = json.loads((rap.RESULTS / "fig6_model_comparison.json").read_text())
    (tmp_path / "fig6_model_comparison.json").write_text(json.dumps(fea))
    partial = dict(fea, partial=True, complete_poses=37)
    partial["settings"] = {"truth_model": "exact", "controller_coefficients": "experiment"}
    (tmp_path / "fig6_1000_exact.json").write_text(json.dumps(partial))
    row = next(
        r
        for r in rap.collect(tmp_path, modules=["analysis.findings_objects"])
        if "Fig. 6" in r["section"]
    )
    assert row["ours"].startswith("37 poses (partial run), exact world, controller on experiment")
    assert row["sources"][:2] == [
        "analysis/results/fig6_1000_exact.json",
        "analysis/results/fig6_model_comparison.json",
    ]


def test_a_module_failing_on_another_runs_json_is_named_not_fatal(tmp_path, monkeypatch):
    def broken(results_dir):
        raise KeyError("summary")

    module = types.ModuleType("fake_broken")
    module.findings = broken
    monkeypatch.setitem(sys.modules, "fake_broken", module)
    monkeypatch.setattr(
        rap, "finding_modules", lambda: ["fake_broken", "analysis.findings_objects"]
    )
    shutil.copy(rap.RESULTS / "detumble.json", tmp_path / "detumble.json")
    assert rap.main(["--out", str(tmp_path)]) == 0
    text = (tmp_path / "results_against_paper.md").read_text()
    assert "`fake_broken`: KeyError" in text and "detumbling" in text
    with pytest.raises(KeyError):  # on the committed JSON (README) a failing module is an error
        rap.collect(modules=["fake_broken"])
