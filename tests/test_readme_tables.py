"""The README's generated tables are the results they report (tools/readme_tables.py)."""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def tool(script):
    return script("tools/readme_tables.py")


def test_readme_tables_match_results(capsys, tool):
    assert tool.main(["--check"]) == 0, capsys.readouterr().out


def test_a_stale_table_is_caught(tmp_path, tool):
    readme = (ROOT / "README.md").read_text()
    assert "<!-- generated: bench -->" in readme
    # one number changed by hand inside a generated block
    stale = readme.replace("<!-- generated: bench -->\n| gait |", "<!-- generated: bench -->\n| gait  |", 1)
    (tmp_path / "README.md").write_text(stale)
    assert tool.main(["--check", "--readme", str(tmp_path / "README.md")]) == 1
    assert tool.main(["--readme", str(tmp_path / "README.md")]) == 0  # rewrite
    assert (tmp_path / "README.md").read_text() == readme


def test_an_unclosed_block_names_it(tmp_path, tool):
    (tmp_path / "README.md").write_text("x\n<!-- generated: bench -->\n| a |\n")
    with pytest.raises(SystemExit, match=r"bench.*no closing"):
        tool.main(["--check", "--readme", str(tmp_path / "README.md")])


def test_bench_courses_refuses_an_unknown_course_and_keeps_the_file(tmp_path, script, capsys):
    tool = script("tools/bench_courses.py")
    text = (ROOT / "results" / "bench.json").read_text()
    (tmp_path / "bench.json").write_text(text)
    assert tool.main(["--courses", "nope", "--why", "x", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'nope'" in err[0] and "tour" in err[0]
    assert (tmp_path / "bench.json").read_text() == text and not (tmp_path / "BENCH.md").exists()


def test_bench_gaits_refuses_a_run_it_cannot_extend_and_keeps_the_files(tmp_path, script, capsys):
    """tools/bench_gaits.py redoes some gaits' rows of a full run in place: with no
    robustness.json beside it, with a quick run or with settings other than the bench's
    now, it says so in one line, exits 2 and writes nothing."""
    import json

    tool = script("tools/bench_gaits.py")
    res = json.loads((ROOT / "results" / "bench.json").read_text())
    bench = tmp_path / "bench.json"
    bench.write_text(json.dumps(res))
    assert tool.main(["--gaits", "walk", "--why", "x", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "robustness.json: not found" in err[0]
    (tmp_path / "robustness.json").write_text((ROOT / "results" / "robustness.json").read_text())
    for bad, what in ((dict(res, mode="quick"), "not a full run"), (dict(res, settings={}), "settings differ")):
        bench.write_text(json.dumps(bad))
        assert tool.main(["--gaits", "walk", "--why", "x", "--out", str(tmp_path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and what in err[0], err
    assert json.loads(bench.read_text()) == dict(res, settings={}) and not (tmp_path / "BENCH.md").exists()
