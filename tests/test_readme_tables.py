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
