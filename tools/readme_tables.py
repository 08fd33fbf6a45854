"""The README's result tables, made from the results they report (one home for each number).

Each generated block of README.md sits between `<!-- generated: NAME -->` and
`<!-- /generated -->`; this script rewrites those blocks from results/bench.json,
results/optimization.json, results/footing.json and results/compare/*.json. The prose
around them is written by hand and says what the numbers mean.

    python tools/readme_tables.py            # rewrite the blocks in place
    python tools/readme_tables.py --check    # exit 1 if a block differs from the results

tests/test_readme_tables.py runs --check, so a result regenerated without its README
table (or a table edited by hand) fails CI.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import optimization as opt  # noqa: E402  (the report's own cells: one formatting of each)

from warpquad.bench.footing import table_lines as footing_table  # noqa: E402

BEGIN = re.compile(r"^<!-- generated: ([a-z_]+) -->$")
END = "<!-- /generated -->"
# the push level each gait must keep (issue 12's targets), for the robustness table
PUSH_TARGET_N = {"walk": 150, "trot": 150, "pace": 150}
PUSH_TARGET_FAST_N = 100  # canter and gallops
LABEL = {"hand_set": "hand-set", "optimized": "optimized"}


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f}%"


def bench_table(b: dict) -> list[str]:
    rows = [
        "| gait | params | fell | speed [m/s] (target) | phase / duty err | f_obj | weakest of 8 pushes [N] "
        "| random pushes survived | steps up / down [cm] | skills passed |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in b["gaits"]:
        sk = r["skills"]
        passed, tot = sum(x["passed"] for x in sk), sum(x["starts"] for x in sk)
        rows.append(
            f"| {r['gait']} | {LABEL[r['params']]} | {r['fallen_worlds']}/{r['worlds']} "
            f"| {r['mean_speed']:.2f} ({r['target_speed']:g}) "
            f"| {r['footfall_phase_error']:.3f} / {r['duty_factor_error']:.3f} | {r['f_obj']:.1f} "
            f"| {r['max_push_n']:.0f} | {100 * r['random_push_survived']:.0f}% at {r['random_push_n']:g} N "
            f"| {100 * r['step_up_m']:.0f} / {100 * r['step_down_m']:.0f} | {passed}/{tot} |"
        )
    return rows


def throughput_text(b: dict) -> list[str]:
    th = b["throughput"]
    return [
        f"In the same run the standing dog ran at {th['warpquad_env_steps_per_s']:,.0f} env-steps/s against "
        f"MuJoCo's {th['mujoco_env_steps_per_s']:,.0f} on the same model (**{th['ratio_vs_mujoco']:.1f}x** on "
        f"{b['machine']['cores']} cores, {th['ratio_vs_mujoco_per_core']:.1f}x per core); the dog with its "
        f"controller costs {th['controller_overhead']:.2f}x the physics-only time per step. "
        f"Full run {b['wall_s'] / 60:.0f} min, commit {b['machine']['commit']}."
    ]


def optimization_table(res: dict) -> list[str]:
    rows = [
        "| gait | search | fell (20 s) hand-set / optimized | speed [m/s] (target) | random pushes survived "
        "| weakest of 8 [N] | steps passed [cm] | skill trials passed "
        f"| confirmation: skill trials from {opt.GATE_CONFIRM_STARTS} other starts | f_obj (ratio) "
        "| beats on every measure | targets |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in res["gaits"]:
        h, p, rp = r["hand_set"], r["optimized"], r["random_pushes"]
        rows.append(
            f"| {r['gait']} | {opt.search_cell(r)} | {h['fallen_worlds']}/{h['worlds']} / "
            f"{p['fallen_worlds']}/{p['worlds']} "
            f"| {h['mean_speed']:.2f} / {p['mean_speed']:.2f} ({h['target_speed']:g}) "
            f"| {100 * rp['hand_set']:.1f}% / {100 * rp['optimized']:.1f}% ({rp['n']} x {rp['force_n']:g} N) "
            f"| {opt.sweep_cell(r)} | {opt.steps_cell(r)} | {opt.skills_cell(r)} "
            f"| {opt.skills_cell(r, 'confirmation')} "
            f"| {h['f_obj']:.1f} / {p['f_obj']:.1f} ({p['f_obj'] / h['f_obj']:.2f}) "
            f"| {opt.verdict(r)} | {opt.targets_cell(r)} |"
        )
    return rows


def held_out_table(res: dict) -> list[str]:
    rows = ["| gait | held-out clip window | f_d hand-set / optimized | lower |", "| --- | --- | --- | --- |"]
    for r in res["gaits"]:
        x = r.get("held_out")
        if x is None:
            continue
        hs, op = x["f_d_hand_set"], x["f_d_optimized"]
        rows.append(f"| {r['gait']} | {x['window']} | {hs:.3f} / {op:.3f} | {'yes' if op < hs else 'no'} |")
    return rows


def compare_table(results: Path) -> list[str]:
    """The comparison with the real dog (results/compare/<gait>.json, benchmarks/compare.py):
    per gait its held-out window, both dogs' footfall patterns, stride periods, foot paths
    and head motion."""
    rows = [
        "| gait (held-out window) | footfall pattern: real / simulated | stride period [s] real / hand-set / "
        "optimized | foot-path RMS [cm], mean of 4 legs: hand-set / optimized (real dog's own scatter) | "
        "head RMS accel. [m/s^2] real / hand-set / optimized |",
        "| --- | --- | --- | --- | --- |",
    ]
    for gait in ("trot", "pace", "canter"):
        path = results / "compare" / f"{gait}.json"
        if not path.exists():
            continue
        d = json.loads(path.read_text())
        real, ctrl = d["real"], {c["label"]: c for c in d["controllers"]}
        hs, op = ctrl["hand_set"], ctrl["optimized"]
        c = d["clip"]
        win = f"{c['name'].replace('_joint_pos.txt', '')} {c['window'][0]}:{c['window'][1]}"

        def pattern(x):
            return (x.get("footfall_pattern") or {}).get("gait", "-").replace("_", " ")

        sims = sorted({pattern(hs), pattern(op)})

        def rms(x):
            return sum(x["foot_path_rms_cm"]) / len(x["foot_path_rms_cm"])

        def three(key, fmt, dogs=(real, hs, op)):
            return " / ".join(format(x[key]["mean"], fmt) for x in dogs)

        rows.append(
            f"| {gait} ({win}) | {pattern(real)} / {' and '.join(sims)} | {three('stride_period', '.3f')} | "
            f"{rms(hs):.1f} / {rms(op):.1f} ({rms(real):.1f}) | {three('head_accel_rms', '.1f')} |"
        )
    return rows


def robustness_table(b: dict) -> list[str]:
    g = {(r["gait"], r["params"]): r for r in b["gaits"]}
    rows = [
        "| gait | weakest of 8 [N] hand-set / optimized (target) | random pushes hand-set / optimized (target) "
        "| steps up / down, hand-set [cm] (target 5 / 5) |",
        "| --- | --- | --- | --- |",
    ]
    for name in dict.fromkeys(r["gait"] for r in b["gaits"]):
        h, q = g[(name, "hand_set")], g.get((name, "optimized"))
        target = PUSH_TARGET_N.get(name, PUSH_TARGET_FAST_N)
        weak = f"{h['max_push_n']:.0f} / {'-' if q is None else format(q['max_push_n'], '.0f')} ({target})"
        rnd = f"{100 * h['random_push_survived']:.0f}% / " + (
            "-" if q is None else f"{100 * q['random_push_survived']:.0f}%"
        )
        rnd += f" at {h['random_push_n']:g} N" + (" (>= 95%)" if name in PUSH_TARGET_N else "")
        rows.append(f"| {name} | {weak} | {rnd} | {100 * h['step_up_m']:.0f} / {100 * h['step_down_m']:.0f} |")
    return rows


def courses_table(b: dict) -> list[str]:
    rows = [
        "| course | terrain | duration [s] | fell | worst segment speed error | worst turn-rate error "
        "| slowest transition to settle [strides] | its gait graph alone [strides] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in b["courses"]:
        t = r["terrain"] if isinstance(r["terrain"], str) else r["terrain"].get("kind")
        st, sg = r.get("worst_strides_to_settle"), r.get("worst_strides_to_graph")
        rows.append(
            f"| {r['course']} | {t} | {r['duration_s']:g} | {r['fallen_worlds']}/{r['worlds']} "
            f"| {_pct(r['worst_speed_error'])} | {_pct(r['worst_turn_rate_error'])} "
            f"| {'-' if st is None else format(st, '.1f')} | {'-' if sg is None else format(sg, '.1f')} |"
        )
    return rows


def blocks(results: Path) -> dict[str, list[str]]:
    """NAME -> the block's lines, from the results folder's JSON files."""
    b = json.loads((results / "bench.json").read_text())
    res = json.loads((results / "optimization.json").read_text())
    footing = json.loads((results / "footing.json").read_text())
    return {
        "bench": bench_table(b),
        "throughput": throughput_text(b),
        "optimization": optimization_table(res),
        "held_out": held_out_table(res),
        "robustness": robustness_table(b),
        "courses": courses_table(b),
        "footing": footing_table(footing),
        "compare": compare_table(results),
    }


def render(readme: str, made: dict[str, list[str]], source: str = "README.md") -> str:
    """readme with every generated block replaced; an unknown or unclosed block is an error."""
    lines, out, i = readme.split("\n"), [], 0
    while i < len(lines):
        out.append(lines[i])
        m = BEGIN.match(lines[i])
        i += 1
        if not m:
            continue
        name = m.group(1)
        if name not in made:
            raise SystemExit(f"{source}: generated block {name!r}: unknown (known: {', '.join(made)})")
        try:
            j = lines.index(END, i)
        except ValueError:
            raise SystemExit(f"{source}: generated block {name!r}: no closing {END}") from None
        out.extend(made[name])
        out.append(END)
        i = j + 1
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if a block differs from the results")
    ap.add_argument("--readme", default=str(ROOT / "README.md"))
    ap.add_argument("--results", default=str(ROOT / "results"))
    a = ap.parse_args(argv)
    path = Path(a.readme)
    old = path.read_text()
    new = render(old, blocks(Path(a.results)), source=str(path))
    if a.check:
        if new != old:
            print(f"{path}: its generated tables differ from {a.results}/: run python tools/readme_tables.py")
            return 1
        print(f"{path}: generated tables match {a.results}/")
        return 0
    if new != old:
        path.write_text(new)
        print(f"{path}: tables rewritten")
    else:
        print(f"{path}: tables already current")
    return 0


if __name__ == "__main__":
    sys.exit(main())
