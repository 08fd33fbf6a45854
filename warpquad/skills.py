"""The skill trials of a gait (issue 13's targets), as one batch of cases.

For one gait and controller, each trial from several seeded starts:
- **turning** left and right at the gait's rate (TURN_RATE_DEG): straight for TURN_START
  seconds (the start's speed ramp), then the turn, blended in at TURN_CHANGE_RATE as a course's
  turning segment is; passed when the dog does not fall, its heading rate over the
  turn's second half is within TURN_TOL of the command, and its speed along its path
  within PATH_SPEED_TOL of the target (a turn must not cost the gait its speed);
- **slopes** of +-SLOPE_DEG (walk, trot and pace: SLOPE_GAITS), uphill and downhill from
  the first metre on;
- **rough ground** of ROUGH_RMS (2 cm for walk, trot and pace; 1 cm for the canter and
  the gallops), correlation length ROUGH_WAVELENGTH;
  both passed when the dog does not fall and keeps UNEVEN_MIN_SPEED of its target speed
  along its path over the run's second half (a dog that stops has not crossed them).
Every trial runs SECONDS (20 s). tools/tune_defaults.py tunes the hand-set defaults on
these trials and `warpquad bench` reports them.
"""

from __future__ import annotations

import numpy as np

from .cases import CaseBatch, run_batch
from .constants import SKILL_SLOPES, SKILL_TURNS
from .control.gait import load_gait
from .terrain import Terrain

TURN_RATE_DEG = {
    "walk": 60.0,
    "trot": 45.0,
    "pace": 45.0,
    "canter": 30.0,
    "transverse_gallop": 20.0,
    "rotary_gallop": 20.0,
}  # [deg/s]
SLOPE_GAITS = ("walk", "trot", "pace")
SLOPE_DEG = 8.0
ROUGH_RMS = {"walk": 0.02, "trot": 0.02, "pace": 0.02}  # [m]; the others ROUGH_RMS_OTHER
ROUGH_RMS_OTHER = 0.01
ROUGH_WAVELENGTH = 0.4  # [m]
ROUGH_SEED = 1
TURN_START = 4.0  # [s] straight before a turn: the start's speed ramp
TURN_TOL = 0.15  # relative error of the heading rate
PATH_SPEED_TOL = 0.15  # relative error of the speed along the path in a turn
# on slopes and rough ground a dog may slow down, but one that has stopped (or crawls) has
# not crossed them: passed also needs this share of the target speed along the path
UNEVEN_MIN_SPEED = 0.5
SECONDS = 20.0


def trials(gait) -> list[dict]:
    """The gait's skill trials: dicts with name, kind (turn, slope, rough), turn [rad/s]
    and turn_start [s], or terrain."""
    g = load_gait(gait)
    out = []
    rate = np.radians(TURN_RATE_DEG[g.name])
    for name, sgn in zip(SKILL_TURNS, (1.0, -1.0)):
        out.append({"name": name, "kind": "turn", "turn": sgn * rate, "turn_start": TURN_START})
    if g.name in SLOPE_GAITS:
        for name, ang in zip(SKILL_SLOPES, (SLOPE_DEG, -SLOPE_DEG)):
            out.append({"name": name, "kind": "slope", "terrain": Terrain(kind="slope", angle_deg=ang)})
    rms = ROUGH_RMS.get(g.name, ROUGH_RMS_OTHER)
    # the field must cover the whole run straight ahead (and some sideways drift)
    x1 = 10.0 + 1.2 * g.target_speed * SECONDS
    rough = Terrain(kind="rough", rms=rms, wavelength=ROUGH_WAVELENGTH, seed=ROUGH_SEED, extent=(-5.0, x1, -6.0, 6.0))
    out.append({"name": "rough", "kind": "rough", "terrain": rough})
    return out


def batch(cands, trial_list, cases, *, seconds: float = SECONDS):
    """(CaseBatch, trial index per case): each of `cases` ((trial index, start seed)
    pairs) run by every candidate (cands (m, P)), case-major. The speed and heading rate
    are measured over the second half of the turn (turns) or of the run."""
    P = np.atleast_2d(np.asarray(cands, dtype=float))
    m = len(P)
    tr_idx = np.repeat([k for k, _ in cases], m)
    seeds = np.repeat([int(sd) for _, sd in cases], m)
    turn = np.array([trial_list[k].get("turn", 0.0) for k in tr_idx])
    ts = np.array([trial_list[k].get("turn_start", 0.0) for k in tr_idx])
    b = CaseBatch.make(
        np.tile(P, (len(cases), 1)),
        seconds=seconds,
        start_seed=seeds,
        speed_from=np.where(turn != 0, ts + 0.5 * (seconds - ts), 0.5 * seconds),
        speed_to=seconds,
        turn_rate=turn,
        turn_start=ts,
        terrain=[trial_list[k].get("terrain", Terrain()) for k in tr_idx],
    )
    return b, tr_idx


def turn_errors(turn, yaw_rate, path_speed, target_speed: float):
    """(heading-rate error, path-speed error) per case, relative to the commanded turn
    rate [rad/s] (0 where it is 0) and the target speed [m/s]; inf where unmeasured (a
    case that fell before its window)."""
    turn = np.asarray(turn, dtype=float)
    safe = np.where(turn != 0, turn, 1.0)
    turn_err = np.where(turn != 0, np.abs(yaw_rate / safe - 1.0), 0.0)
    speed_err = np.abs(path_speed / target_speed - 1.0)
    return tuple(np.where(np.isfinite(x), x, np.inf) for x in (turn_err, speed_err))


def judge(gait, trial_list, tr_idx, res) -> dict:
    """Per case: passed, fell, heading-rate error and path-speed error (arrays)."""
    g = load_gait(gait)
    turn = np.array([trial_list[k].get("turn", 0.0) for k in tr_idx])
    fell = res.fallen.copy()
    turn_err, speed_err = turn_errors(turn, res.yaw_rate, res.path_speed, g.target_speed)
    moving = np.where(np.isfinite(res.path_speed), res.path_speed, 0.0) >= UNEVEN_MIN_SPEED * g.target_speed
    ok = ~fell & np.where(turn != 0, (turn_err <= TURN_TOL) & (speed_err <= PATH_SPEED_TOL), moving)
    return {"passed": ok, "fell": fell, "turn_err": turn_err, "speed_err": speed_err}


def run_skills(
    dog,
    gait,
    params=None,
    *,
    starts: int = 4,
    seconds: float = SECONDS,
    seed: int = 0,
    runner=None,
    threads=None,
    device="cpu",
):
    """The gait's skill trials for one controller (None: the defaults) from `starts` seeded
    starts, `seconds` long: per trial the falls, passes, mean heading rate [deg/s] and
    path speed [m/s] over the measured window (JSON-ready)."""
    g = load_gait(gait)
    p = g.params.default if params is None else np.asarray(params, dtype=float)
    tl = trials(g)
    rng = np.random.default_rng([seed, 13])
    seeds = rng.integers(0, 2**31 - 1, size=starts)
    b, tr_idx = batch(p, tl, [(k, sd) for k in range(len(tl)) for sd in seeds], seconds=seconds)
    res = run_batch(dog, g, b, runner=runner, threads=threads, device=device)
    j = judge(g, tl, tr_idx, res)
    out = []
    for k, t in enumerate(tl):
        sel = tr_idx == k
        stand = sel & ~j["fell"]
        row = {
            "name": t["name"],
            "kind": t["kind"],
            "starts": int(sel.sum()),
            "fell": int(j["fell"][sel].sum()),
            "passed": int(j["passed"][sel].sum()),
            "path_speed": float(np.mean(res.path_speed[stand])) if stand.any() else None,
        }
        if t["kind"] == "turn":
            row["turn_rate_target_deg"] = float(np.degrees(t["turn"]))
            row["turn_rate_deg"] = float(np.degrees(np.mean(res.yaw_rate[stand]))) if stand.any() else None
            # over the starts that stood (a fallen one has no rate to measure; its fall counts)
            err = j["turn_err"][stand]
            row["turn_rate_error"] = float(np.max(err)) if stand.any() and np.all(np.isfinite(err)) else None
        else:
            row["terrain"] = t["terrain"].describe()
        out.append(row)
    return {"gait": g.name, "seconds": seconds, "starts": starts, "trials": out}
