"""The checked-in P_* layout matches params.py (regenerate: python tools/gen_layout.py)."""

import importlib.util
from pathlib import Path

from warpquad.control import layout
from warpquad.control.params import PARAM_NAMES

ROOT = Path(__file__).resolve().parents[1]


def test_layout_matches_params():
    spec = importlib.util.spec_from_file_location("gen_layout", ROOT / "tools" / "gen_layout.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    assert (ROOT / "warpquad" / "control" / "layout.py").read_text() == gen.render(), (
        "warpquad/control/layout.py is stale: run python tools/gen_layout.py"
    )
    for i, n in enumerate(PARAM_NAMES):
        assert getattr(layout, "P_" + n.upper()) == i
    assert len(PARAM_NAMES) == layout.P_COUNT
