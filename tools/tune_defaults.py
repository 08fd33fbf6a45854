"""Tune a gait's hand-set defaults for balance: survive pushes from any side at the gait's
push level, and keep the gait acceptance (no fall, speed, footfalls, duty factors).

This is how scenes/gaits/<gait>.toml's defaults were found after the firm ground and the
balance terms came in (docs/controller.md). A greedy stochastic search (the paper's) on
the batched case runner (warpquad.cases), feasibility first:

- U unpushed trials (seeded starts, S seconds): each must not fall, run within
  SPEED_TOL of the target speed after MEASURE_FROM, keep every footfall phase within
  PHASE_TOL and every duty factor within DUTY_TOL of the gait graph (tighter than the
  acceptance's 0.08 / 0.1, for margin); each miss counts by how far it misses;
- K pushed trials, drawn once: a uniformly random direction, a random trunk link, a
  random phase of the first cycle after 4 s, the gait's push level held 0.2 s (the
  sweep's survival criterion: no fall within 5 s, speed over the last 2 s within 20%);
- skill trials (issue 13's targets, warpquad.skills): turning left and right at the
  gait's rate after 4 s straight (no fall, measured rate within 15%, path speed within
  15%), slopes of +-8 degrees (walk, trot, pace) and rough ground (2 cm RMS for walk,
  trot, pace, 1 cm for the others): no fall;
- step trials (--steps, issue 12's step sweep): a step up and one down of each height
  across the path, met at STEP_AT of the run; passed as the sweep passes one: no fall, and
  the mean speed over the last 2 s within 20% of the target (a miss counts by how far).

Score = 100 x (misses of the unpushed and skill trials) + (pushes not survived) +
1e-3 f_obj: lower is better.
The gait graph (lift-off phases, swing fractions) and the speed stay fixed; every other
free parameter may move. Checkpoints every iteration; --resume continues.

    python tools/tune_defaults.py --gait trot [--iterations 30] [--population 24] [--pushes 12] [--sweep-phases 2]
        [--steps 0.02,0.05] [--out out/tune-trot] [--resume] [--write]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import warp as wp  # noqa: E402

wp.config.log_level = 30

import warpquad as wq  # noqa: E402
from warpquad.cases import CaseBatch, LocalRunner  # noqa: E402
from warpquad.constants import LEGS  # noqa: E402
from warpquad.control.gait import load_params_file  # noqa: E402
from warpquad.evaluate import GAIT_PUSH_LEVEL, TRUNK_LINKS  # noqa: E402
from warpquad.io import atomic_write_text  # noqa: E402
from warpquad.objective import objective_terms  # noqa: E402
from warpquad.reference import load_reference  # noqa: E402
from warpquad.robustness import SweepConfig  # noqa: E402
from warpquad.search import params_toml, perturb  # noqa: E402
from warpquad.skills import PATH_SPEED_TOL, TURN_TOL, turn_errors  # noqa: E402
from warpquad.skills import trials as skill_trials  # noqa: E402
from warpquad.terrain import Terrain  # noqa: E402
from warpquad.trajectory import phase_distance  # noqa: E402

SPEED_TOL = 0.04  # relative (the target is 5%)
PHASE_TOL = 0.07  # cycles (the acceptance is 0.08)
DUTY_TOL = 0.09  # (the acceptance is 0.1)
MEASURE_FROM = 5.0  # [s]
STEP_AT = 0.5  # a step trial's edge: where the target speed has the dog at this fraction of the run
SWEEP = SweepConfig()  # the push and step sweeps' criteria: pushed and step trials are judged by them
FIXED = ("speed",) + tuple(f"liftoff_{leg}" for leg in LEGS) + tuple(f"swing_{leg}" for leg in LEGS)


def trials(dog, g, *, starts, pushes, level, seed, skills=True, sweep_phases=0, steps=(), seconds=14.0):
    """The tuner's trials: dicts with kind (gait, push, turn, slope, rough), start_seed and
    the push, turn or terrain of each. sweep_phases > 0 adds the push sweep's 8 pushes
    (chest and pelvis, from the front, back, left and right) at the level, each at that
    many evenly spread phases: the cases behind the target "all 8 at every phase"."""
    from warpquad.robustness import DIRECTIONS, LEG_FRAMES

    rng = np.random.default_rng([seed, 911])
    out = [{"kind": "gait", "start_seed": int(rng.integers(0, 2**31 - 1))} for _ in range(starts)]
    for link in LEG_FRAMES.values():
        for d in DIRECTIONS.values():
            for k in range(sweep_phases):
                out.append(
                    {
                        "kind": "push",
                        "start_seed": int(rng.integers(0, 2**31 - 1)),
                        "link": dog.link_index(link),
                        "force": np.array(d) * level,
                        "phase": k / sweep_phases,
                    }
                )
    for _ in range(pushes):
        ang = rng.uniform(0, 2 * np.pi)
        out.append(
            {
                "kind": "push",
                "start_seed": int(rng.integers(0, 2**31 - 1)),
                "link": dog.link_index(TRUNK_LINKS[int(rng.integers(0, len(TRUNK_LINKS)))]),
                "force": np.array([np.cos(ang), np.sin(ang), 0.0]) * level,
                "phase": float(rng.uniform()),
            }
        )
    if skills:
        for t in skill_trials(g):
            out.append({**t, "start_seed": int(rng.integers(0, 2**31 - 1))})
    if len(steps):
        edge = STEP_AT * g.target_speed * seconds
        srng = np.random.default_rng([seed, 912])  # its own stream: the other trials stay as they were
        for h in steps:
            for sgn in (1.0, -1.0):
                out.append(
                    {
                        "kind": "step",
                        "terrain": Terrain(kind="step", step_x=edge, step_height=sgn * float(h)),
                        "start_seed": int(srng.integers(0, 2**31 - 1)),
                    }
                )
    return out


def trial_batch(dog, g, cands, trial_list, *, seconds):
    """(CaseBatch, kinds (cases,), judge time (cases,)): every candidate on every trial (trial-major)."""
    n, m = len(trial_list), len(cands)
    P = np.tile(cands, (n, 1))
    tr = np.repeat(np.arange(n), m)
    T = P[:, g.params.index("stride_period")]
    kinds = np.array([trial_list[k]["kind"] for k in tr])
    pushed = kinds == "push"
    phase = np.array([trial_list[k].get("phase", 0.0) for k in tr])
    t_push = np.ceil(4.0 / T - 1e-9) * T + phase * T
    t_end = np.where(pushed, t_push + SWEEP.duration + SWEEP.recover, seconds)
    horizon = float(max(seconds, t_end.max()))
    turn = np.array([trial_list[k].get("turn", 0.0) for k in tr])
    turn_start = np.array([trial_list[k].get("turn_start", 0.0) for k in tr])
    # turns: measured over the turn's second half (warpquad.skills)
    turn_from = turn_start + 0.5 * (seconds - turn_start)
    batch = CaseBatch.make(
        P,
        seconds=horizon,
        start_seed=[trial_list[k]["start_seed"] for k in tr],
        push_link=[trial_list[k].get("link", -1) for k in tr],
        push_force=[trial_list[k].get("force", np.zeros(3)) for k in tr],
        push_start=np.where(pushed, t_push, 0.0),
        push_duration=np.where(pushed, SWEEP.duration, 0.0),
        speed_from=np.where(
            pushed | (kinds == "step"), t_end - SWEEP.speed_window, np.where(turn != 0, turn_from, MEASURE_FROM)
        ),
        speed_to=t_end,
        features_from=MEASURE_FROM,
        turn_rate=turn,
        turn_start=turn_start,
        terrain=[trial_list[k].get("terrain", Terrain()) for k in tr],
    )
    return batch, kinds, t_end


def score(g, ref, cands, res, kinds, t_end, trial_list, seconds):
    """Per candidate: score, misses, survived pushes, f_obj (see the module docstring)."""
    n, m = len(trial_list), len(cands)
    tgt = g.target_speed
    fell = res.fallen & (res.fall_time < t_end)
    rel = np.abs(res.speed / tgt - 1.0)
    rel = np.where(np.isfinite(rel), rel, 1.0)
    f = res.features
    P = np.tile(cands, (n, 1))
    exp_ph = np.array([g.footfall_phase(v) for v in P])
    exp_du = np.array([g.duty_factor(v) for v in P])
    ph = np.nan_to_num(phase_distance(f["footfall_phase"], exp_ph), nan=0.5).max(axis=1)
    du = np.abs(f["duty_factor"] - exp_du).max(axis=1)
    gait_miss = (
        np.maximum(rel - SPEED_TOL, 0) / SPEED_TOL
        + np.maximum(ph - PHASE_TOL, 0) / PHASE_TOL
        + np.maximum(du - DUTY_TOL, 0) / DUTY_TOL
    )
    turn_cmd = np.array([trial_list[k].get("turn", 0.0) for k in np.repeat(np.arange(n), m)])
    # unmeasured (inf: fell before the window) counts as 1; a fall costs 10 anyway
    turn_err, pspeed = (
        np.where(np.isfinite(x), x, 1.0) for x in turn_errors(turn_cmd, res.yaw_rate, res.path_speed, tgt)
    )
    skill_miss = np.maximum(turn_err - TURN_TOL, 0) / TURN_TOL + np.maximum(pspeed - PATH_SPEED_TOL, 0) / PATH_SPEED_TOL
    step_miss = np.maximum(rel - SWEEP.speed_tol, 0) / SWEEP.speed_tol
    by_kind = np.select([kinds == "gait", kinds == "push", kinds == "step"], [gait_miss, 0.0, step_miss], skill_miss)
    miss = np.where(fell, 10.0, by_kind)
    survived = ~fell & (rel <= SWEEP.speed_tol)
    terms = objective_terms(f, ref, target_speed=tgt, fallen=res.fallen, fall_time=res.fall_time, seconds=seconds)
    shape = (n, m)
    kind_t = np.array([t["kind"] for t in trial_list])
    push_t = kind_t == "push"
    misses = miss.reshape(shape)[~push_t].sum(axis=0)
    surv = survived.reshape(shape)[push_t].sum(axis=0)
    fobj = terms["f_obj"].reshape(shape)[kind_t == "gait"].mean(axis=0)
    return 100.0 * misses + (int(push_t.sum()) - surv) + 1e-3 * fobj, misses, surv, fobj


def write_defaults(g, vec, note: str):
    """Replace the defaults in the gait file (bounds and comments kept)."""
    path = Path(g.path)
    lines = path.read_text().splitlines()
    vals = g.params.to_dict(vec)
    out = []
    import re

    for ln in lines:
        mt = re.match(r"^(\w+) = \{ default = ([^,]+),(.*)$", ln)
        if mt and mt.group(1) in vals:
            ln = f"{mt.group(1)} = {{ default = {vals[mt.group(1)]:.4f},{mt.group(3)}"
        out.append(ln)
    text = "\n".join(out) + "\n"
    if note and note not in text:
        text = text.replace("\n[gait]", f"# {note}\n\n[gait]", 1)
    atomic_write_text(path, text)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--gait", required=True)
    ap.add_argument("--iterations", type=int, default=30)
    ap.add_argument("--population", type=int, default=24)
    ap.add_argument("--starts", type=int, default=2)
    ap.add_argument("--pushes", type=int, default=12, help="random pushes (direction, trunk link, phase)")
    ap.add_argument("--sweep-phases", type=int, default=0, help="add the sweep's 8 pushes at this many phases each")
    ap.add_argument("--seconds", type=float, default=14.0)
    ap.add_argument("--level", type=float, default=None, help="push force [N] (default the gait's level)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--p", type=float, default=0.25)
    ap.add_argument("--step", type=float, default=0.1)
    ap.add_argument("--out", default=None)
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--write", action="store_true", help="write the best as the gait file's defaults")
    ap.add_argument("--start", default=None, help="start from this parameter file")
    ap.add_argument("--no-skills", action="store_true", help="no turning, slope or rough-ground trials")
    ap.add_argument(
        "--steps", default="", help="step heights [m], comma-separated: a step up and one down of each (default none)"
    )
    a = ap.parse_args()
    dog = wq.load_dog()
    g = wq.load_gait(a.gait)
    ref = load_reference(g.name)
    level = a.level or GAIT_PUSH_LEVEL[g.name]
    out = Path(a.out or f"out/tune-{g.name}")
    out.mkdir(parents=True, exist_ok=True)
    space = g.params
    free = space.free.copy()
    for k in FIXED:
        free[space.index(k)] = False

    class _Space:  # the gait's space with the gait graph held fixed
        size = space.size
        lower, upper = space.lower, space.upper

        def clip(self, v):
            return space.clip(v)

    sp = _Space()
    sp.free = free
    rng = np.random.default_rng(a.seed)
    best = space.default.copy() if a.start is None else load_params_file(a.start, g)
    best_score, hist, it0 = None, [], 0
    ck = out / "checkpoint.json"
    if a.resume and ck.exists():
        c = json.loads(ck.read_text())
        best, best_score, hist, it0 = np.array(c["best"]), c["best_score"], c["history"], c["iteration"] + 1
        rng.bit_generator.state = c["rng"]
    runner = LocalRunner(dog, g)
    trial_list = trials(
        dog,
        g,
        starts=a.starts,
        pushes=a.pushes,
        level=level,
        seed=a.seed,
        skills=not a.no_skills,
        sweep_phases=a.sweep_phases,
        steps=[float(x) for x in a.steps.split(",") if x.strip()],
        seconds=a.seconds,
    )
    n_push = sum(t["kind"] == "push" for t in trial_list)
    print(
        f"{g.name}: {len(trial_list)} trials per candidate ({', '.join(sorted({t['kind'] for t in trial_list}))}), "
        f"push level {level:g} N",
        flush=True,
    )

    def evaluate(cands):
        b, kinds, t_end = trial_batch(dog, g, cands, trial_list, seconds=a.seconds)
        res = runner.run(b)
        return score(g, ref, cands, res, kinds, t_end, trial_list, a.seconds)

    t0 = time.time()
    if best_score is None:
        s, mi, su, fo = evaluate(best[None])
        best_score = float(s[0])
        print(
            f"start: score {best_score:.3f} (misses {mi[0]:.2f}, pushes survived {su[0]}/{n_push}, "
            f"f_obj {fo[0]:.1f}) [{time.time() - t0:.0f} s]",
            flush=True,
        )
    for it in range(it0, a.iterations):
        t1 = time.time()
        cands = perturb(rng, best, sp, a.population, p=a.p, step=a.step)
        s, mi, su, fo = evaluate(cands)
        i = int(np.argmin(s))
        improved = s[i] < best_score
        if improved:
            best, best_score = cands[i].copy(), float(s[i])
        hist.append(
            {
                "iteration": it,
                "best_score": best_score,
                "cand_misses": float(mi[i]),
                "cand_survived": int(su[i]),
                "cand_f_obj": float(fo[i]),
                "wall_s": time.time() - t1,
            }
        )
        atomic_write_text(
            ck,
            json.dumps(
                {
                    "best": best.tolist(),
                    "best_score": best_score,
                    "history": hist,
                    "iteration": it,
                    "rng": rng.bit_generator.state,
                }
            ),
        )
        print(
            f"[{it + 1}/{a.iterations}]{'*' if improved else ' '} best {best_score:.3f}  (this round: misses "
            f"{mi[i]:.2f}, survived {su[i]}/{n_push}, f_obj {fo[i]:.1f})  {time.time() - t1:.0f} s",
            flush=True,
        )
        if best_score < 1.0:  # no miss and every push survived: only f_obj is left, the optimizer's job
            print("clean: every trial passed; stopping", flush=True)
            break
    atomic_write_text(out / "best.toml", params_toml(g, best, header=f"tune_defaults {g.name}: score {best_score:.3f}"))
    if a.write:
        write_defaults(g, best, "")
        print(f"wrote the defaults of {g.path}")
    runner.close()


if __name__ == "__main__":
    main()
