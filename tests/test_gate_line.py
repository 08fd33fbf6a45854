"""tools/gate_line.py: points along a line between parameter files, on the gate's draws."""

import json

import pytest


@pytest.fixture
def tool(script):
    return script("tools/gate_line.py")


def test_the_line_reads_the_gates_own_measures(tool, capsys):
    """At t = 0 from the hand-set the point is the hand-set, and its f_obj over the gate's
    starts is the one the canter's committed gate row records (the same draw, bit for bit
    to the printed rounding); a missing file is one line, exit 2."""
    opt = tool.opt
    rows = json.loads((opt.ROOT / "results" / "optimization.json").read_text())["gaits"]
    hand = next(r for r in rows if r["gait"] == "canter")["gate"]["tried"][0]
    assert (
        tool.main(["--gait", "canter", "--to", "scenes/gaits/optimized/canter.toml", "--t", "0", "--skill-starts", "1"])
        == 0
    )
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["t"] == 0.0 and out["fell"] == hand["fallen_worlds"] and out["f_obj"] == round(hand["f_obj"], 2)
    assert set(out["skills"]) == set(hand["skills"]) and out["skill_starts"] == 1
    with pytest.raises(SystemExit) as e:
        tool.main(["--gait", "canter", "--to", "nope.toml", "--t", "0"])
    assert e.value.code == 2
    assert capsys.readouterr().err.count("\n") == 1
