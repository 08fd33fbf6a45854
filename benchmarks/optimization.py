"""Re-optimize the gaits with the default robust search and report hand-set vs optimized.

For each gait: `warpquad optimize --gait G` with its default settings (greedy search on
the robust evaluator: 4 starts + 4 pushes at the gait's level, 12 s, feasibility first)
into out/optimize-<gait>; then the acceptance gate (gate()), which writes
scenes/gaits/optimized/<gait>.toml; then both parameter sets scored on
- the search's own trials (score, feasible, f_obj);
- 16 starts x 20 s (falls, mean speed, f_obj and its terms), as `warpquad bench` does;
- random pushes at the gait's push level (warpquad push --random: direction, trunk
  link and phase drawn, 0.2 s), the fraction survived; the 8-push sweep; the step sweep;
- the skill trials (warpquad.skills), and the gate's confirmation of the shipped point
  (its skill trials from GATE_CONFIRM_STARTS other starts, beside the hand-set's);
- for trot, pace and canter, f_d against a clip window the search did not use (HELD_OUT).
"Beats hand-set" (compare_measures) = no more falls, a speed error no larger (or within
the 5% target), no fewer random pushes survived, a weakest of the 8 pushes no weaker,
steps no lower, every skill trial and every trial of the confirmation passed from no
fewer starts, and a lower f_obj. Writes results/optimization.{md,json}.

The gate: the search scores 4 pushes of 0.5-1x the gait's level; users judge a gait on
many pushes at the full level. So the shipped file is the point furthest along the segment
from the hand-set defaults to the search's best (alpha = 1, 0.875, ..., 0.125; every point
is within the bounds) that beats the hand-set on every measure, and runs within 5% of its target speed
(the issue's target, where a slow hand-set would allow more), over *other* draws than
the report's (GATE_PUSHES random pushes with seed GATE_SEED, GATE_STARTS starts x 20 s with seed
GATE_START_SEED), and on the bench's 8-push sweep (deterministic: the issue's own measure).
Where none does, the point that misses the fewest measures, by the least, is shipped, and
the table says so.

    python benchmarks/optimization.py [--gaits ...] [--iterations 40] [--resume] [--skip-search] [--out results]
"""

import argparse
import fcntl
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import warp as wp

wp.config.log_level = 30

import warpquad as wq  # noqa: E402
from warpquad.bench.machine import machine_info  # noqa: E402
from warpquad.bench.suite import FULL, evaluate_controller  # noqa: E402
from warpquad.compare import WINDOWS  # noqa: E402
from warpquad.constants import GREEDY_STEP, PUSH_FORCE_LOW  # noqa: E402
from warpquad.control.gait import gaits_dir, load_params_file  # noqa: E402
from warpquad.evaluate import Evaluator, TrialConfig  # noqa: E402
from warpquad.io import atomic_write_text  # noqa: E402
from warpquad.mocap import load_clip  # noqa: E402
from warpquad.objective import objective_terms  # noqa: E402
from warpquad.reference import build_from_clip  # noqa: E402
from warpquad.robustness import random_pushes, step_sweep, sweep, weakest_force  # noqa: E402
from warpquad.search import SearchConfig, as_written, params_toml  # noqa: E402
from warpquad.skills import run_skills  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# Searches with more than the default settings: the options each gait's search adds to
# `warpquad optimize --gait G` (and so its out/optimize-G-<tag> folder: out_tag). Why each
# asks what it does, and the searches that failed their gate: results/search_log.md.
SEARCH_OPTIONS = {
    "walk": [
        *("--pushes", "8", "--push-floor", "1", "--sweep-phases", "4", "--sweep-force", "75"),
        *("--skills", "turn:4,slope,rough:4", "--step-up", "0.05", "--step-down", "0.06"),
        *("--population", "16", "--step", "0.03", "--sweep-start", "exact"),
    ],
    # from the file shipped at 7f752f3 with its hind duty factors toward the real dog's
    # (data/search_starts/trot.toml), with the bench's sweeps and steps in its trials
    "trot": [
        *("--pushes", "12", "--push-floor", "1", "--sweep-phases", "4", "--sweep-force", "165"),
        *("--skills", "turn:2,slope,rough:4", "--step-up", "0.1", "--step-down", "0.06", "--sweep-start", "exact"),
        *("--population", "16", "--step", "0.05", "--params", "data/search_starts/trot.toml"),
    ],
    "pace": [
        *("--pushes", "8", "--push-floor", "1", "--sweep-phases", "4", "--push-force", "155"),
        *("--skills", "turn,slope,rough:4", "--population", "16"),
    ],
    # the committed row's search; one from the shipped file with rough ground from 4 starts
    # in its trials overfitted them, and its gate from its start passed a point that lost a
    # random push on the report (results/search_log.md, Canter)
    "canter": ["--pushes", "8", "--sweep-phases", "4", "--skills", "turn"],
    # from the file shipped at 46a17c9, with the bench's sweeps, steps and turns in its
    # trials; its best gated with the hand-set's lead change (the search predates it)
    "transverse_gallop": [
        *("--pushes", "12", "--push-floor", "1", "--sweep-phases", "4", "--sweep-force", "70"),
        *("--skills", "turn:2", "--step-up", "0.04", "--step-down", "0.05", "--sweep-start", "exact"),
        *("--population", "16", "--step", "0.05", "--params", "data/search_starts/transverse_gallop.toml"),
    ],
    # from the file shipped at 46a17c9, with the transverse gallop's trials at its own
    # sweep force and steps (that file's search, from the one shipped at 9d22e5a with 8
    # step trials, and why: results/search_log.md)
    "rotary_gallop": [
        *("--pushes", "12", "--push-floor", "1", "--sweep-phases", "4", "--sweep-force", "65"),
        *("--skills", "turn:2", "--step-up", "0.02", "--step-down", "0.06", "--sweep-start", "exact"),
        *("--population", "16", "--step", "0.05", "--params", "data/search_starts/rotary_gallop_46a17c9.toml"),
    ],
}
# The gate's points along hand-set -> best, in eighths: with quarters the walk's point at
# 0.75 missed only by running 5.1% slow (alpha 1: 1.8%) and a climb, and the canter's at
# 0.25 only by the sweep (89.5 N against 101.9), where a point between may pass.
GATE_ALPHAS = (1.0, 0.875, 0.75, 0.625, 0.5, 0.375, 0.25, 0.125)
# Between the first passing eighth and the failing one above it the gate bisects twice
# (to 1/32): the walk's point at 0.875 passed with f_obj 0.756 x the hand-set's and the
# one at 1 ran 5.3% slow and lost two climbs and two descents of 12; the transverse
# gallop's at 0.625 passed with 0.769 x and the one at 0.75 (0.725 x) missed one left
# turn of 12. Each bisection costs one gate measurement (about 1.5 minutes on one core).
# With it the pace moved from 0.75 to 0.875 and the transverse gallop to 0.65625; the
# walk's 0.90625 and 0.9375 lost climbs and descents, so it stayed at 0.875.
GATE_REFINE = 2
SPEED_TOL = 0.05  # the "mean speed within 5% of target" (relative)
GATE_PUSHES = 128
GATE_STARTS = 8  # unpushed starts x 20 s
GATE_SEED = 6  # the report's random pushes use seed 5: selection and report draw apart
GATE_START_SEED = 9  # the report's 16 x 20 s use evaluate_controller's seed 7
# Skill trials (warpquad.skills: turning at the gait's rate, slopes, rough ground): neither
# the search nor the first gates tried them, and the optimized canter shipped at c839f96
# passed 1 of the bench's 12 against the hand-set's 11 (it fell in every turn). So a
# shipped file must pass each skill trial from at least as many starts as the hand-set.
# 12 starts a trial (a trial costs 12 x 20 s: 3-4 s for a gait's 4-5 trials here), on
# other starts than the report's and the bench's (seed 0).
SKILL_STARTS = 12
GATE_SKILL_SEED = 9
# The gate runs each skill trial from 16 x the report's starts: a point failing a share r
# of its starts passes n starts with probability (1 - r)^n, so a rare failure needs many
# (r = 1%: 62% at 48, 15% at 192; r = 5%: 8.5% at 48, 5e-5 at 192). Each point costs a
# gait's 3-5 trials 192 x 20 s: 2-3 min on 2 cores. Why 192, and the pace's point that
# fails about 1 start in 100: docs/objective.md.
GATE_SKILL_STARTS = 192
# The point the gate would ship runs its skill trials once more, from twice as many other
# starts, beside the hand-set on the same draw; it ships only if it passes each from no
# fewer (else the next passing point below is confirmed). The pace's point at alpha
# 0.96875 passed all 192 of its gate's rough starts, and then failed 6 of 460 other starts
# (the hand-set none of 1036): 192 starts pass a point that fails 1 in 100 with
# probability 15%; 192 + 384 with 0.3%.
GATE_CONFIRM_STARTS = 2 * GATE_SKILL_STARTS
GATE_CONFIRM_SEED = 10
REPORT_SKILL_SEED = 5
# clip windows the references (scenes/reference, and so the searches) did not use: the
# comparison's (warpquad.compare.WINDOWS, where each is justified)
HELD_OUT = {g: (clip, a, b) for g, (clip, (a, b), _why) in WINDOWS.items()}


def held_out_f_d(dog, gait, params, worlds=8, seconds=12.0):
    """Mean f_d of a controller against the held-out clip window's reference."""
    clip_name, a, b = HELD_OUT[gait.name]
    ref = build_from_clip(load_clip(clip_name).window(a, b), gait.name, dog)
    tr = wq.rollout(dog, gait, seconds, params=params, worlds=worlds, seed=11, record_hz=0, features_from=4.0)
    t = objective_terms(
        tr.features, ref, target_speed=gait.target_speed, fallen=tr.fallen, fall_time=tr.fall_time, seconds=seconds
    )
    return float(np.mean(t["f_d"])), f"{clip_name} {a}:{b}"


def push_measure(dog, gait, best, n: int) -> dict:
    """Fractions of n random pushes at the gait's level survived, hand-set and optimized
    (seed 5: the same pushes for both, other than the gate's)."""
    res = {k: random_pushes(dog, gait, n, params=p, seed=5) for k, p in (("hand_set", None), ("optimized", best))}
    return {"n": n, "force_n": res["hand_set"]["force_n"], **{k: r["survived_fraction"] for k, r in res.items()}}


def shipped_rows(a):
    """[(row, Gait, committed optimized parameters)] for the gaits listed in a.gaits among
    the rows of OUT/optimization.json."""
    res = json.loads((Path(a.out) / "optimization.json").read_text())
    out = []
    for row in res["gaits"]:
        if row["gait"] in a.gaits:
            gait = wq.load_gait(row["gait"])
            out.append((row, gait, load_params_file(gaits_dir() / "optimized" / f"{gait.name}.toml", gait)))
    return out


def save_rows(out, rows, top: dict):
    """Merge rows (one per gait) into OUT/optimization.json and rewrite optimization.md,
    under a lock: runs over different gaits (a search, a redo) may end at once, and each
    read the file when it began. The file's other gaits' rows are kept (rows of an older
    format, without the random pushes, are dropped); `top` replaces or adds report-level
    entries (the machine)."""
    path = Path(out) / "optimization.json"
    with open(Path(out) / ".optimization.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        old = json.loads(path.read_text()) if path.exists() else {}
        done = {r["gait"] for r in rows}
        kept = [r for r in old.get("gaits", []) if "random_pushes" in r and r["gait"] not in done]
        res = {**old, **top, "gaits": sorted(kept + rows, key=lambda r: list(wq.GAITS).index(r["gait"]))}
        atomic_write_text(path, json.dumps(res, indent=2) + "\n")
        atomic_write_text(Path(out) / "optimization.md", report(res))


def both(measure):
    """(dog, gait, best) -> {"hand_set": measure(dog, gait, None), "optimized": measure(dog, gait, best)}."""
    return lambda dog, gait, best: {"hand_set": measure(dog, gait, None), "optimized": measure(dog, gait, best)}


REDO_FLAGS = {
    "random_pushes": "--pushes-only",
    "skills": "--skills-only",
    "weakest_push_n": "--sweep-only",
    "steps": "--steps-only",
    "confirmation": "--confirm-only",
}


def redo_rows(dog, a, key: str, measure):
    """--pushes-only / --skills-only / --sweep-only / --steps-only / --confirm-only: row[key] = measure(dog,
    gait, shipped file) again for the listed gaits' rows of OUT/optimization.json, and their
    verdicts (the gate rows stay as they were)."""
    rows = shipped_rows(a)
    machine = machine_info()
    for row, gait, best in rows:
        row[key] = measure(dog, gait, best)
        row["beats_hand_set"] = beats(row)
        row.setdefault("redone", {})[key] = {"machine": machine, "why": a.why}
        print(row["gait"], row[key], row["beats_hand_set"], flush=True)
    save_rows(a.out, [row for row, _, _ in rows], {f"machine_{key}": machine})


def measure_both(
    dog, gait, best, settings: dict, pushes: int, weakest=None, steps=None, confirmation=None
) -> tuple[dict, int]:
    """The report's measures of the hand-set and of `best`: the search's trials (settings:
    the search's recorded config), 16 starts x 20 s, `pushes` random pushes, the 8-push
    sweep (weakest: {"hand_set", "optimized"} [N] already measured, e.g. by the gate), the
    step sweep (steps: likewise), the skill trials, the gate's confirmation (the gate's
    skill trials again from GATE_CONFIRM_STARTS starts of GATE_CONFIRM_SEED; confirmation:
    likewise already measured; confirm_measure) and, where the gait has
    one, the held-out f_d. Returns (those row entries, the search's trials per
    candidate)."""
    ev = Evaluator(dog, gait, SearchConfig.from_dict(settings).trials)
    s = ev(np.stack([gait.params.default, best]))
    ev.close()
    weakest = weakest or both(weakest_push)(dog, gait, best)
    steps = steps or both(highest_steps)(dog, gait, best)
    m = {
        "trials": {"hand_set": s.row(0), "optimized": s.row(1)},
        "hand_set": evaluate_controller(dog, gait, None, seconds=20.0, worlds=16, after=5.0),
        "optimized": evaluate_controller(dog, gait, best, seconds=20.0, worlds=16, after=5.0),
        "random_pushes": push_measure(dog, gait, best, pushes),
        "weakest_push_n": weakest,
        "steps": steps,
        "skills": skills_measure(dog, gait, best),
        "confirmation": confirmation or confirm_measure(dog, gait, best),
    }
    if gait.name in HELD_OUT:
        hs, win = held_out_f_d(dog, gait, None)
        op, _ = held_out_f_d(dog, gait, best)
        m["held_out"] = {"window": win, "f_d_hand_set": hs, "f_d_optimized": op}
    return m, ev.trials_per_candidate


def rescore_rows(dog, a):
    """--rescore: measure the listed gaits' committed optimized files, and their hand-sets,
    again on every measure of the report (measure_both), without a search or a gate: for
    after a hand-set changes and its optimized file does not (a parameter the file leaves
    off, so its trajectories are unchanged). The search and gate records stay as they
    were; the gate's were measured against the hand-set of their day."""
    rows = shipped_rows(a)
    for row, gait, best in rows:
        row.update(measure_both(dog, gait, best, row["settings"], a.pushes)[0])
        row["rescored"] = {"machine": machine_info(), "why": a.rescore}
        row.pop("redone", None)  # every measure is new
        row["beats_hand_set"] = beats(row)
        print(row["gait"], row["weakest_push_n"], row["random_pushes"], row["beats_hand_set"], flush=True)
    save_rows(a.out, [row for row, _, _ in rows], {})


def weakest_push(dog, gait, params) -> float:
    """The weakest of the bench's 8 pushes [N] (warpquad.robustness.sweep with the full
    bench's settings: 0.2 s, weakest of 4 phases). Deterministic: no draw to keep apart."""
    return weakest_force(sweep(dog, gait, params, config=FULL.push))


def highest_steps(dog, gait, params) -> dict:
    """{"up", "down"}: the highest step [m] passed at every edge position, with every lower
    one, as the full bench measures it (warpquad.robustness.step_sweep with the bench's
    heights, edge positions and survival criterion). Deterministic: no draw to keep apart."""
    r = step_sweep(dog, gait, params, heights=FULL.step_heights, offsets=FULL.step_offsets, config=FULL.push)
    return {"up": r["up"]["max_height"], "down": r["down"]["max_height"]}


def skill_passes(dog, gait, params, seed: int, starts: int = SKILL_STARTS) -> dict:
    """{skill trial name: starts passed of `starts`} (warpquad.skills, 20 s each)."""
    r = run_skills(dog, gait, params, starts=starts, seed=seed)
    return {t["name"]: t["passed"] for t in r["trials"]}


def skills_measure(dog, gait, best, seed: int = REPORT_SKILL_SEED, starts: int = SKILL_STARTS) -> dict:
    """Skill trials of the hand-set and of `best` from `starts` starts of `seed`, the same
    draw for both, as a row holds them (the report's: seed REPORT_SKILL_SEED, other starts
    than the gate's)."""
    return {
        "starts": starts,
        "seed": seed,
        **{k: skill_passes(dog, gait, p, seed, starts) for k, p in (("hand_set", None), ("optimized", best))},
    }


def confirm_measure(dog, gait, best) -> dict:
    """The gate's confirmation as a report measure: skills_measure from GATE_CONFIRM_STARTS
    starts of GATE_CONFIRM_SEED (a gate that ran it measured exactly these, bit for bit: its
    row takes them from there, gate_confirmation)."""
    return skills_measure(dog, gait, best, GATE_CONFIRM_SEED, GATE_CONFIRM_STARTS)


def gate_confirmation(gate_rows, alpha, measure_point=None) -> dict | None:
    """The confirmation a gate measured for the point it shipped (confirm_measure's form).
    Where it confirmed no point at all: None. Where it did (so it holds the hand-set's) but
    not the shipped one (a fallback point): the point's is measure_point() (None: None)."""
    chosen = next(t for t in gate_rows if t["alpha"] == alpha)
    if "confirm_skills" not in gate_rows[0]:
        return None
    if "confirm_skills" not in chosen:
        if measure_point is None:
            return None
        chosen = {**chosen, "confirm_skills": measure_point()}
    return {
        "starts": GATE_CONFIRM_STARTS,
        "seed": GATE_CONFIRM_SEED,
        "hand_set": gate_rows[0]["confirm_skills"],
        "optimized": chosen["confirm_skills"],
    }


def gate_starts(dog, gait, params) -> dict:
    """evaluate_controller over the gate's unpushed starts (GATE_STARTS x 20 s, seed
    GATE_START_SEED): falls, speed error, f_obj and the rest."""
    return evaluate_controller(dog, gait, params, seconds=20.0, worlds=GATE_STARTS, after=5.0, seed=GATE_START_SEED)


def _gate_measures(dog, gait, params) -> dict:
    m = gate_starts(dog, gait, params)
    push = random_pushes(dog, gait, GATE_PUSHES, params=params, seed=GATE_SEED)["survived_fraction"]
    keys = ("fallen_worlds", "speed_error", "f_obj")
    return {
        **{k: m[k] for k in keys},
        "pushes": push,
        "weakest_push_n": weakest_push(dog, gait, params),
        "steps": highest_steps(dog, gait, params),
        "skills": skill_passes(dog, gait, params, GATE_SKILL_SEED, GATE_SKILL_STARTS),
    }


def gate(dog, gait, searched: np.ndarray, origin: np.ndarray | None = None):
    """(alpha, parameters, rows tried): the largest alpha in GATE_ALPHAS whose point
    origin + alpha (searched - origin) (origin: the hand-set unless given, e.g. the
    search's start, --gate-from start) beats the hand-set on every measure over the
    gate's own draws and runs within SPEED_TOL of its target speed (gate_verdict), then
    refined by GATE_REFINE bisections between it and the failing alpha above it; of the
    passing points, the largest whose skill trials also pass again from
    GATE_CONFIRM_STARTS other starts (confirmed(); none: on down GATE_ALPHAS); if none
    passes, fallback_alpha's choice among those tried."""
    h = gait.params.default.copy()
    o = h if origin is None else np.asarray(origin, dtype=float)
    ref = _gate_measures(dog, gait, None)
    rows = [{"alpha": 0.0, **ref}]
    # printed as it comes, like each alpha's below: a gate stopped early has written nothing
    print(f"  gate {gait.name} hand-set: {ref}", flush=True)

    def tried(alpha):
        # measured as the file will hold it: the push sweep's weakest push is a threshold,
        # and the canter's point at alpha 0.25 held 89.5 N unrounded, 86.4 N as written
        p = as_written(o + alpha * (searched - o))
        m = _gate_measures(dog, gait, p)
        v = gate_verdict(ref, m)
        ok = v["all"]
        rows.append({"alpha": alpha, **m, "beats": ok, "missed": [k for k, x in v.items() if k != "all" and not x]})
        print(f"  gate {gait.name} alpha {alpha:g}: {m} -> {'pass' if ok else 'no'}", flush=True)
        return ok, p

    def confirmed(alpha, p):
        # the skill trials again from GATE_CONFIRM_STARTS other starts, beside the hand-set's
        # (measured once a gate, kept in its row)
        if "confirm_skills" not in rows[0]:
            rows[0]["confirm_skills"] = skill_passes(dog, gait, None, GATE_CONFIRM_SEED, GATE_CONFIRM_STARTS)
            print(f"  gate {gait.name} hand-set confirm: {rows[0]['confirm_skills']}", flush=True)
        s = skill_passes(dog, gait, p, GATE_CONFIRM_SEED, GATE_CONFIRM_STARTS)
        ok = skills_hold(rows[0]["confirm_skills"], s)
        row = next(r for r in rows if r["alpha"] == alpha)
        row["confirm_skills"] = s
        if not ok:
            row["beats"] = False
            row["missed"].append("confirm_skills")
        print(f"  gate {gait.name} alpha {alpha:g} confirm: {s} -> {'pass' if ok else 'no'}", flush=True)
        return ok

    for i, alpha in enumerate(GATE_ALPHAS):
        ok, p = tried(alpha)
        if not ok:
            continue
        # bisect towards the failing alpha above (none above alpha 1): f_obj falls as alpha grows
        passing = [(alpha, p)]
        lo, hi = alpha, (GATE_ALPHAS[i - 1] if i > 0 else None)
        for _ in range(GATE_REFINE if hi is not None else 0):
            mid = 0.5 * (lo + hi)
            ok_mid, p_mid = tried(mid)
            if ok_mid:
                lo = mid
                passing.append((mid, p_mid))
            else:
                hi = mid
        # the largest passing point that also passes the confirmation; none: on down the eighths
        for a_, p_ in sorted(passing, key=lambda t: -t[0]):
            if confirmed(a_, p_):
                return a_, p_, rows
    alpha = fallback_alpha(rows)
    return alpha, as_written(o + alpha * (searched - o)), rows


def meets_speed_target(o: dict) -> bool:
    """The issue's speed target for a shipped file: a speed error within SPEED_TOL (the
    gate's "speed_target", the report's "speed_5pct")."""
    return o["speed_error"] <= SPEED_TOL


def gate_verdict(h: dict, o: dict) -> dict:
    """compare_measures(h, o) and, as "speed_target", the issue's speed target for a
    shipped file: a speed error within SPEED_TOL. Beating the hand-set allows a slow
    hand-set's error; the gate does not, since it would ship a file that misses the
    target (the transverse gallop's hand-set runs 5.1% slow on the gate's starts, and
    its search's best 5.05%: no larger, so passing, but slow)."""
    v = compare_measures(h, o)
    v["speed_target"] = meets_speed_target(o)
    v["all"] = v["all"] and v["speed_target"]
    return v


def shortfall(h: dict, o: dict) -> float:
    """How far o misses h on the measures gate_verdict() fails, each relative to its
    own scale, summed: falls per world of the trial, the speed error beyond SPEED_TOL in
    units of SPEED_TOL, the random pushes and the weakest push as fractions of the
    hand-set's, f_obj as a fraction of the hand-set's, and per skill trial the starts
    short as a fraction of the hand-set's starts passed (a turn lost in every start costs
    1, one start of 12 costs 1/12), on the gate's draw and on its confirmation's where
    both rows hold one (confirm_skills). 0 where o misses nothing."""
    v = gate_verdict(h, o)
    out = 0.0
    if not v["falls"]:
        out += (o["fallen_worlds"] - h["fallen_worlds"]) / GATE_STARTS
    if not v["speed_target"]:  # (a speed error above the hand-set's is above SPEED_TOL too)
        out += (o["speed_error"] - SPEED_TOL) / SPEED_TOL
    if not v["pushes"]:
        out += (h["pushes"] - o["pushes"]) / max(h["pushes"], 1e-9)
    if not v["f_obj"]:
        out += (o["f_obj"] - h["f_obj"]) / max(abs(h["f_obj"]), 1e-9)
    if not v.get("push_sweep", True):
        out += (h["weakest_push_n"] - o["weakest_push_n"]) / max(h["weakest_push_n"], 1e-9)
    if not v.get("skills", True):
        out += skills_shortfall(h["skills"], o["skills"])
    if not v.get("steps", True):  # (a hand-set passing no step counts as passing the lowest)
        lowest = FULL.step_heights[0]
        out += sum(max(h["steps"][d] - o["steps"][d], 0) / max(h["steps"][d], lowest) for d in ("up", "down"))
    # the gate's confirmation (its rows' confirm_skills; not in gate_verdict, which the gate
    # runs before confirming), as the skill trials: a point refused by it alone misses by
    # the starts it lost there, not by nothing
    if h.get("confirm_skills") is not None and o.get("confirm_skills") is not None:
        out += skills_shortfall(h["confirm_skills"], o["confirm_skills"])
    return out


def skills_shortfall(h: dict, o: dict) -> float:
    """Per skill trial of h ({trial name: starts passed}), the starts o passed fewer, as a
    fraction of h's (0 where skills_hold)."""
    return sum(max(n - o.get(k, 0), 0) / max(n, 1) for k, n in h.items())


def fallback_alpha(rows) -> float:
    """Where no point passes the gate: the one that misses the fewest measures, then the
    one that misses them by the least (shortfall()), then the larger alpha. (Shipping the
    search's best regardless, the first rule, shipped an optimized canter that fell in
    every turn when the gate had not yet looked at turns; the larger alpha alone after the
    fewest misses shipped a transverse gallop whose one miss was the left turn, lost in
    every start, over a point that missed one start of it.)"""
    ref = rows[0]
    tried = [r for r in rows if r["alpha"] > 0]
    return min(tried, key=lambda r: (len(r["missed"]), shortfall(ref, r), -r["alpha"]))["alpha"]


# Where the gate's line starts: the hand-set (the default), or the search's start, its
# --params file (--gate-from start). A search from a shipped file starts at a point that
# beat the hand-set; the line from the hand-set to its best need not pass through it. The
# canter's search from its shipped file (results/search_log.md): on the gate's 192 rough
# starts the line from that start crossed from 178, 54, 166, 179 and 112 at 0, 0.25, 0.5,
# 0.75 and 1, the one from the hand-set from 112 and 109 at 1 and 0.875.
GATE_FROM_HAND_SET = "hand-set"


def gate_origin(gait, where: str) -> np.ndarray:
    """The gate line's origin: the hand-set's parameters (GATE_FROM_HAND_SET) or those of
    the parameter file at `where` (a path from the repository root)."""
    if where == GATE_FROM_HAND_SET:
        return gait.params.default.copy()
    return load_params_file(ROOT / where, gait)


def search_start(extra: list[str]) -> str | None:
    """The --params file of a search's options (None: the hand-set)."""
    return extra[extra.index("--params") + 1] if "--params" in extra else None


def reconstructed_best(gait, results_dir):
    """(the search's best, source) where its out/ directory is gone: from the committed
    optimized file and the gate alpha its row in results_dir/optimization.json records,
    best = hand-set + (committed - hand-set) / alpha (the committed file holds 9
    significant digits: exact at alpha 1, to that rounding / alpha otherwise), clamped to
    the bounds; source holds
    the old row (its search's settings, wall time and cases) and a note for the header."""
    path = Path(results_dir) / "optimization.json"
    rows = {r["gait"]: r for r in json.loads(path.read_text())["gaits"]} if path.exists() else {}
    if gait.name not in rows:
        raise SystemExit(f"{gait.name}: no search output and no row in {path} to rebuild it from")
    row = rows[gait.name]
    alpha = row["gate"]["alpha"] if row.get("gate") else 1.0
    h = gate_origin(gait, (row.get("gate") or {}).get("from", GATE_FROM_HAND_SET))
    shipped = load_params_file(gaits_dir() / "optimized" / f"{gait.name}.toml", gait)
    best = np.clip(h + (shipped - h) / alpha, gait.params.lower, gait.params.upper)
    how = f"rebuilt from the committed file at its gate alpha {alpha:g}: the search's out/ was not kept"
    return best, {"row": row, "how": how}


def skills_hold(h: dict, o: dict) -> bool:
    """Every skill trial of h ({trial name: starts passed}) passed by o from no fewer
    starts (a trial o lacks: none)."""
    return all(o.get(k, 0) >= n for k, n in h.items())


def compare_measures(h: dict, o: dict) -> dict:
    """Each measure of issue 11, o against h (dicts of fallen_worlds, speed_error, pushes
    survived, weakest_push_n, f_obj): no more falls, speed error no larger (or within 5%),
    no fewer random pushes survived, a weakest of the 8 pushes no weaker (the issue's
    ">= the hand-set's", as the sweep reports it: the last force survived), lower f_obj,
    every skill trial passed from no fewer starts, steps up and down no lower (the step
    sweep's highest passed), every trial of the gate's confirmation (its skill trials from
    GATE_CONFIRM_STARTS other starts) passed from no fewer; and "all". A measure a row
    lacks is left out."""
    out = {
        "falls": o["fallen_worlds"] <= h["fallen_worlds"],
        "speed": o["speed_error"] <= max(h["speed_error"], SPEED_TOL),
        "pushes": o["pushes"] >= h["pushes"],
        "f_obj": o["f_obj"] < h["f_obj"],
    }
    if h.get("weakest_push_n") is not None and o.get("weakest_push_n") is not None:
        out["push_sweep"] = o["weakest_push_n"] >= h["weakest_push_n"]
    if h.get("skills") is not None and o.get("skills") is not None:
        out["skills"] = skills_hold(h["skills"], o["skills"])
    if h.get("steps") is not None and o.get("steps") is not None:
        out["steps"] = all(o["steps"][d] >= h["steps"][d] for d in ("up", "down"))
    if h.get("confirmation") is not None and o.get("confirmation") is not None:
        out["confirmation"] = skills_hold(h["confirmation"], o["confirmation"])
    out["all"] = all(out.values())
    return out


# The targets for the shipped file beyond "beats the hand-set": f_obj at most this
# fraction of the hand-set's (16 x 20 s), and for these gaits a lower f_d on the held-out window.
F_OBJ_RATIO_TARGET = 0.75
HELD_OUT_TARGET = ("trot", "canter")


def targets(row) -> dict:
    """The issue's targets of a report row: every measure beaten, 0 falls, speed within
    5% of target, f_obj <= F_OBJ_RATIO_TARGET x the hand-set's, and (HELD_OUT_TARGET)
    a lower held-out f_d; and "all"."""
    o, h = row["optimized"], row["hand_set"]
    out = {
        "beats": row["beats_hand_set"]["all"],
        "no_falls": o["fallen_worlds"] == 0,
        "speed_5pct": meets_speed_target(o),
        "f_obj_ratio": o["f_obj"] <= F_OBJ_RATIO_TARGET * h["f_obj"],
    }
    if row["gait"] in HELD_OUT_TARGET and "held_out" in row:
        out["held_out_f_d"] = row["held_out"]["f_d_optimized"] < row["held_out"]["f_d_hand_set"]
    out["all"] = all(out.values())
    return out


def beats(row) -> dict:
    """The verdict of a report row: the shipped parameters against the hand-set."""
    p = row["random_pushes"]
    w = row.get("weakest_push_n", {})
    sk = row.get("skills", {})
    st = row.get("steps", {})
    cf = row.get("confirmation", {})

    def side(k):
        return {
            **row[k],
            "pushes": p[k],
            "weakest_push_n": w.get(k),
            "skills": sk.get(k),
            "steps": st.get(k),
            "confirmation": cf.get(k),
        }

    return compare_measures(side("hand_set"), side("optimized"))


_TAG_CHARS = str.maketrans({",": None, " ": None, ":": "x", "/": "_"})


def out_tag(extra: list[str]) -> str:
    """The out/optimize-<gait>-<tag> folder's tag of a search's SEARCH_OPTIONS: each option
    without its dashes, folder-safe, joined ("--skills turn,rough:4" -> "skillsturnroughx4";
    the committed rows' commands name these folders)."""
    return "".join(x.strip("-").translate(_TAG_CHARS) for x in extra)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--gaits", nargs="+", default=list(wq.GAITS))
    ap.add_argument("--out", default=str(ROOT / "results"))
    ap.add_argument("--skip-search", action="store_true", help="only re-evaluate the committed optimized files")
    ap.add_argument("--iterations", type=int, default=40, help="search iterations (warpquad optimize's default)")
    ap.add_argument("--resume", action="store_true", help="continue (or extend) out/optimize-<gait>")
    ap.add_argument("--pushes", type=int, default=256, help="random pushes per controller at the gait's level")
    # one measure redone (or every one, --rescore) per run: given two, only the first checked would run
    redo = ap.add_mutually_exclusive_group()
    redo.add_argument(
        "--pushes-only",
        action="store_true",
        help="only redo the random pushes (and the verdict) of the rows in OUT/optimization.json",
    )
    redo.add_argument(
        "--skills-only",
        action="store_true",
        help="only redo the skill trials (and the verdict) of the rows in OUT/optimization.json",
    )
    redo.add_argument(
        "--sweep-only",
        action="store_true",
        help="only redo the 8-push sweep of both controllers (and the verdict) of the rows in OUT/optimization.json",
    )
    redo.add_argument(
        "--steps-only",
        action="store_true",
        help="only redo the step sweep of both controllers (and the verdict) of the rows in OUT/optimization.json",
    )
    redo.add_argument(
        "--confirm-only",
        action="store_true",
        help="only redo the gate's confirmation (the skill trials of both controllers from "
        f"{GATE_CONFIRM_STARTS} starts, seed {GATE_CONFIRM_SEED}) and the verdict of the rows in OUT/optimization.json",
    )
    ap.add_argument("--why", default=None, help="with --pushes-only / --skills-only / ...: what changed (recorded)")
    ap.add_argument("--no-gate", action="store_true", help="ship the search's best as it is (alpha = 1, not gated)")
    ap.add_argument(
        "--gate-from",
        choices=(GATE_FROM_HAND_SET, "start"),
        default=GATE_FROM_HAND_SET,
        help="the gate's line: from the hand-set (default) or from the search's start (its --params file) to its best",
    )
    redo.add_argument(
        "--rescore",
        metavar="WHY",
        default=None,
        help="measure the committed optimized files and their hand-sets again, no search or gate "
        "(WHY, recorded: what changed in the hand-set)",
    )
    a = ap.parse_args()
    dog = wq.load_dog()
    if a.rescore:
        return rescore_rows(dog, a)
    if a.pushes_only:
        return redo_rows(dog, a, "random_pushes", lambda d, g, b: push_measure(d, g, b, a.pushes))
    if a.skills_only:
        return redo_rows(dog, a, "skills", skills_measure)
    if a.sweep_only:
        return redo_rows(dog, a, "weakest_push_n", both(weakest_push))
    if a.steps_only:
        return redo_rows(dog, a, "steps", both(highest_steps))
    if a.confirm_only:
        return redo_rows(dog, a, "confirmation", confirm_measure)
    rows = []
    for name in a.gaits:
        gait = wq.load_gait(name)
        out = ROOT / "out" / f"optimize-{name}"
        extra = SEARCH_OPTIONS.get(name, [])
        if extra:
            out = ROOT / "out" / f"optimize-{name}-{out_tag(extra)}"
        rel_out = str(out.relative_to(ROOT))  # recorded as the user would type it, from the repository root
        cmd = ["warpquad", "optimize", "--gait", name, "--iterations", str(a.iterations), *extra, "--out", rel_out]
        # (checked before the search runs: refused after it, its minutes would be lost)
        origin_path = GATE_FROM_HAND_SET if a.gate_from == GATE_FROM_HAND_SET else search_start(extra)
        if origin_path is None:
            print(
                f"benchmarks/optimization.py: {name}: --gate-from start: its search starts from the hand-set "
                "(no --params in SEARCH_OPTIONS)",
                file=sys.stderr,
            )
            return 2
        if not a.skip_search:
            print(" ".join(cmd), flush=True)
            resume = ["--resume"] if a.resume and (out / "checkpoint.json").exists() else []
            subprocess.run([sys.executable, "-m", "warpquad", *cmd[1:], *resume], check=True, cwd=ROOT)
        if a.skip_search and not (out / "best.toml").exists():
            searched, source = reconstructed_best(gait, a.out)
            # only the search the row records can be rebuilt: one with other options
            # (SEARCH_OPTIONS changed) writes elsewhere, and gating the old line instead
            # would pass for gating the new search
            if f"--out {rel_out}" not in source["row"]["command"]:
                print(
                    f"benchmarks/optimization.py: {name}: {rel_out}/best.toml not found, and "
                    f"{Path(a.out) / 'optimization.json'} records another search ({source['row']['command']})",
                    file=sys.stderr,
                )
                return 2
        else:
            searched, source = load_params_file(out / "best.toml", gait), None
        origin = gate_origin(gait, origin_path)
        alpha, best, gate_rows = (1.0, searched, None) if a.no_gate else gate(dog, gait, searched, origin)
        opt_dir = gaits_dir() / "optimized"
        opt_dir.mkdir(parents=True, exist_ok=True)
        passed = gate_rows is not None and any(t.get("beats") for t in gate_rows)
        verdict = "passed the acceptance gate" if passed else "no point passed the gate: the one missing fewest"
        if gate_rows is None:
            verdict = "not gated"
        where = f"{out.relative_to(ROOT)}/best.toml" if source is None else source["how"]
        header = (
            f"benchmarks/optimization.py: {name}, alpha = {alpha:g} along {origin_path} -> the search's best "
            f"({where}); {verdict}"
        )
        atomic_write_text(opt_dir / f"{name}.toml", params_toml(gait, best, header=header))
        if source is None:
            ck = json.loads((out / "checkpoint.json").read_text())
            # the search's own iteration count (--skip-search: not this run's --iterations)
            cmd[cmd.index("--iterations") + 1] = str(ck["config"]["iterations"])
            search = {
                "command": " ".join(cmd),
                "settings": ck["config"],
                "search_wall_s": ck["history"][-1]["seconds"],  # over all of its runs (a resume adds up)
                "cases": ck["history"][-1]["cases"],
            }
        else:
            # (its cases already count the start point's)
            search = {k: source["row"][k] for k in ("command", "settings", "search_wall_s", "cases")}
        weakest = steps = confirmation = None
        # the gate measured both (the sweeps have no draw, the confirmation the same draw:
        # the same again)
        if gate_rows is not None:
            chosen = next(t for t in gate_rows if t["alpha"] == alpha)
            weakest, steps = (
                {"hand_set": gate_rows[0][k], "optimized": chosen[k]} for k in ("weakest_push_n", "steps")
            )
            confirmation = gate_confirmation(
                gate_rows, alpha, lambda g=gait, b=best: skill_passes(dog, g, b, GATE_CONFIRM_SEED, GATE_CONFIRM_STARTS)
            )
        m, per_candidate = measure_both(dog, gait, best, search["settings"], a.pushes, weakest, steps, confirmation)
        row = {
            "gait": name,
            **search,
            "cases": search["cases"] + (per_candidate if source is None else 0),  # + the start point's
            **m,
            "gate": None if gate_rows is None else {"alpha": alpha, "from": origin_path, "tried": gate_rows},
        }
        row["beats_hand_set"] = beats(row)
        rows.append(row)
        print(json.dumps({k: v for k, v in row.items() if k != "settings"}), flush=True)
    save_rows(a.out, rows, {"machine": machine_info()})


def push_cell(r) -> str:
    p = r.get("random_pushes")
    if p is None:
        return "-"
    return f"{100 * p['hand_set']:.0f}% / {100 * p['optimized']:.0f}% ({p['n']} x {p['force_n']:g} N)"


def gate_cell(r) -> str:
    g = r.get("gate")
    if g is None:
        return "not gated"
    passed = any(t.get("beats") for t in g["tried"])
    where = g.get("from", GATE_FROM_HAND_SET)
    return (
        f"{g['alpha']:g}"
        + ("" if where == GATE_FROM_HAND_SET else f" from {where}")
        + ("" if passed else " (none passed)")
    )


def verdict(r) -> str:
    b = r.get("beats_hand_set")
    if b is None:
        return "-"
    if b["all"]:
        return "yes"
    return "no: " + ", ".join(k for k in b if k != "all" and not b[k])


def targets_cell(r) -> str:
    t = targets(r)
    if t["all"]:
        return "met"
    return "missed: " + ", ".join(k for k in t if k != "all" and not t[k])


def sweep_cell(r) -> str:
    w = r.get("weakest_push_n")
    return "-" if w is None else f"{w['hand_set']:.0f} / {w['optimized']:.0f}"


def steps_cell(r) -> str:
    """The step sweep's highest steps passed [cm], hand-set / optimized, up and down."""
    st = r.get("steps")
    if st is None:
        return "-"
    h, o = st["hand_set"], st["optimized"]
    return f"up {100 * h['up']:g} / {100 * o['up']:g}, down {100 * h['down']:g} / {100 * o['down']:g}"


def search_cell(r) -> str:
    s, t = r["settings"], r["settings"]["trials"]
    level = "" if t["push_force"] is None else f", pushes to {t['push_force']:g} N"
    floor = t.get("push_floor", PUSH_FORCE_LOW)
    if floor == 1.0:
        level += ", every push at the full level"
    elif floor != PUSH_FORCE_LOW:
        level += f", pushes at {floor:g}-1 x the level"
    sw = t.get("sweep_phases", 0)
    sf = t.get("sweep_force")
    rungs = t.get("sweep_rungs", 1)
    at = "" if sf is None else f" at {sf:g} N" if rungs == 1 else f" at {sf:g} N and {rungs - 1} rungs below"
    sweep = f" + {8 * sw * rungs} sweep{at}" if sw else ""
    sk = t.get("skills", "")
    skills = f" + skills ({sk.replace(',', ', ')})" if sk else ""
    hs = [f"{w} {100 * t[f'step_{w}']:g} cm" for w in ("up", "down") if t.get(f"step_{w}", 0.0)]
    heights = {k: t[k] for k in ("step_up", "step_down") if k in t}
    cfg = TrialConfig(**heights, sweep_start=t.get("sweep_start", "seeded"))
    exact = cfg.sweep_start == "exact"
    n_steps = len(cfg.step_ladder())
    steps = f" + {n_steps * t['step_offsets']} steps ({', '.join(hs)}{', every rung' if exact else ''})" if hs else ""
    if exact and (sw or hs):
        steps += f" as the bench runs them (unperturbed start{', own edges' if hs else ''})"
    cmd = r.get("command", "").split()
    start = f", from {cmd[cmd.index('--params') + 1]}" if "--params" in cmd else ""
    if s.get("step", GREEDY_STEP) != GREEDY_STEP:
        start += f", steps of {s['step']:g} x the ranges"
    return (
        f"{s['iterations']} x {s['population']}, {t['starts']} + {t['pushes']}{sweep}{skills}{steps} trials{level}"
        f"{start}"
    )


def skills_cell(r, key: str = "skills") -> str:
    """Skill-trial starts passed, hand-set / optimized, of trials x starts (key: the
    report's skill trials, or the gate's "confirmation" of them)."""
    sk = r.get(key)
    if sk is None:
        return "-"
    h, o = sk["hand_set"], sk["optimized"]
    worse = [k for k, n in h.items() if o.get(k, 0) < n]
    tail = f"; fewer: {', '.join(worse)}" if worse else ""
    return f"{sum(h.values())} / {sum(o.values())} of {len(h) * sk['starts']}{tail}"


def report(res) -> str:
    m = res["machine"]
    s0 = res["gaits"][0]["settings"]
    t = s0["trials"]
    out = [
        "# Optimization: hand-set vs optimized",
        "",
        f"Machine: {m['cpu']} ({m['cores']} cores), warp {m['warp']}, commit {m['commit']}. "
        "`python benchmarks/optimization.py`: for each gait `warpquad optimize --gait G` "
        f"({s0['method']} search; search column: iterations x candidates, unpushed starts + pushed trials, "
        f"each {t['seconds']:g} s, pushes of 0.5-1x the gait's level unless the row names another top; "
        f"feasible = no fall and speed within {100 * t['speed_tol']:.0f}% in every trial; f_obj "
        f"({t['statistic']} over the unpushed trials) decides among feasible ones), then the gate, then both "
        "parameter sets on 16 starts x 20 s, on random pushes at the gait's level and on the bench's 8-push "
        "sweep, on the bench's step sweep and on the skill trials (warpquad.skills: turns, slopes, rough "
        "ground; 12 starts x 20 s each, "
        "seed 5). Targets: beats the hand-set on every measure, 0 falls, speed within 5%, f_obj <= "
        f"{F_OBJ_RATIO_TARGET:g} x the hand-set's, and for {' and '.join(HELD_OUT_TARGET)} a lower f_d on the "
        "held-out window.",
        "",
        "| gait | search | search wall [min] | cases | trials: f_obj hand-set / optimized (feasible) "
        "| 20 s: fell hand-set / optimized | speed [m/s] hand-set / optimized (target) | f_obj hand-set / optimized "
        "| ratio | random pushes survived hand-set / optimized | weakest of 8 pushes [N] hand-set / optimized "
        "| steps passed [cm] hand-set / optimized | skill trials passed hand-set / optimized "
        f"| confirmation ({GATE_CONFIRM_STARTS} starts a trial, seed {GATE_CONFIRM_SEED}) hand-set / optimized "
        "| beats hand-set on every measure | targets | gate alpha |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in res["gaits"]:
        h, o = r["hand_set"], r["optimized"]
        th, to = r["trials"]["hand_set"], r["trials"]["optimized"]
        out.append(
            f"| {r['gait']} | {search_cell(r)} | {r['search_wall_s'] / 60:.1f} | {r['cases']} | "
            f"{th['f_obj']:.1f} "
            f"({'yes' if th['feasible'] else 'no'}) / {to['f_obj']:.1f} ({'yes' if to['feasible'] else 'no'}) | "
            f"{h['fallen_worlds']}/16 / {o['fallen_worlds']}/16 | {h['mean_speed']:.2f} / {o['mean_speed']:.2f} "
            f"({h['target_speed']:g}) | {h['f_obj']:.1f} / {o['f_obj']:.1f} | {o['f_obj'] / h['f_obj']:.2f} | "
            f"{push_cell(r)} | {sweep_cell(r)} | {steps_cell(r)} | {skills_cell(r)} | "
            f"{skills_cell(r, 'confirmation')} | {verdict(r)} | "
            f"{targets_cell(r)} | {gate_cell(r)} |"
        )
    for r in res["gaits"]:
        if r.get("note"):  # what the row's run did that the columns do not say (kept in the JSON)
            out += ["", f"{r['gait']}: {r['note']}"]
        if "rescored" in r:
            x = r["rescored"]
            out += [
                "",
                f"{r['gait']}: measured again at commit {x['machine']['commit']} (`--rescore`), its file unchanged, "
                f"because its hand-set changed: {x['why']}. Its gate alpha was chosen against the hand-set before.",
            ]
        for key, x in r.get("redone", {}).items():
            what = key.replace("_", " ")
            out += [
                "",
                f"{r['gait']}: {what} measured again at commit {x['machine']['commit']} (`{REDO_FLAGS[key]}`)"
                + (f": {x['why']}" if x.get("why") else "")
                + ". The other columns are as they were.",
            ]
    held = [r for r in res["gaits"] if "held_out" in r]
    if held:
        out += [
            "",
            "Gate alpha: the shipped file is origin + alpha x (search's best - origin), the origin the hand-set "
            "unless the column names the search's start (`--gate-from start`), the largest alpha of "
            f"{', '.join(f'{x:g}' for x in GATE_ALPHAS)} (then {GATE_REFINE} bisections towards the failing one above) "
            "that beat the hand-set on every measure and ran within 5% of its target speed over the gate's own "
            f"draws ({GATE_PUSHES} random pushes, {GATE_STARTS} starts x 20 s, the skill trials from "
            f"{GATE_SKILL_STARTS} other starts; not the ones above) and on the 8-push sweep and the step sweep "
            "(no draw: the same sweeps as the bench's), and whose skill trials then passed again from "
            f"{GATE_CONFIRM_STARTS} further starts, beside the hand-set's on the same draw (the confirmation: "
            "gates from this wave's pace row on).",
        ]
        out += [
            "",
            "f_d against a clip window the search did not use (its reference was built from another):",
            "",
            "| gait | held-out window | f_d hand-set | f_d optimized |",
            "| --- | --- | --- | --- |",
        ]
        for r in held:
            x = r["held_out"]
            out.append(f"| {r['gait']} | {x['window']} | {x['f_d_hand_set']:.4f} | {x['f_d_optimized']:.4f} |")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    sys.exit(main())
