"""tools/push_screen.py: its variants of a gait's hand-set (the screen itself runs the
sweep's own cases, which tests/test_robustness.py covers)."""

import numpy as np
import pytest

import warpquad as wq
from warpquad.errors import SceneError


def test_variants_override_the_hand_set_and_refuse_bad_values(script):
    screen = script("tools/push_screen.py")
    g = wq.load_gait("walk")
    assert np.array_equal(screen.variant(g, "base"), g.params.default)
    v = screen.variant(g, "sfp_lateral=0.2,lf_kd=15")
    changed = np.flatnonzero(v != g.params.default)
    assert sorted(g.params.names[i] for i in changed) == ["lf_kd", "sfp_lateral"]
    assert v[g.params.index("sfp_lateral")] == 0.2
    with pytest.raises(SceneError, match="not name=value"):
        screen.variant(g, "no_such_param=1")
    with pytest.raises(SceneError, match="not name=value"):
        screen.variant(g, "sfp_lateral")
    with pytest.raises(SceneError, match=r"sfp_lateral.*outside bounds"):
        screen.variant(g, "sfp_lateral=0.9")
