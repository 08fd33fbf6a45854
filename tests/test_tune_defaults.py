"""tools/tune_defaults.py: the step trials it adds for the step sweep's target."""

import numpy as np

import warpquad as wq


def test_step_trials_leave_the_others_as_they_were(script, dog):
    tune = script("tools/tune_defaults.py")
    g = wq.load_gait("walk")
    kw = dict(starts=2, pushes=3, level=150.0, seed=4, seconds=14.0)
    base = tune.trials(dog, g, **kw)
    with_steps = tune.trials(dog, g, steps=(0.02, 0.05), **kw)
    # the same trials first (their draws untouched), then an up and a down per height
    assert len(with_steps) == len(base) + 4
    for a, b in zip(base, with_steps, strict=False):
        assert a["kind"] == b["kind"] and a["start_seed"] == b["start_seed"]
        assert np.array_equal(a.get("force", 0), b.get("force", 0))
    steps = with_steps[len(base) :]
    assert [t["kind"] for t in steps] == ["step"] * 4
    assert [t["terrain"].step_height for t in steps] == [0.02, -0.02, 0.05, -0.05]
    # the edge is where the target speed has the dog halfway through the run
    assert all(t["terrain"].step_x == tune.STEP_AT * g.target_speed * 14.0 for t in steps)
