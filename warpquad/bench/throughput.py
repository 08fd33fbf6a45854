"""Throughput: the dog holding its standing pose under PD, warpquad against MuJoCo.

Both engines run the same model (export_mjcf), the same PD gains (MuJoCo position
actuators with kp, kv and force ranges equal to the dog's), dt = 1 ms, semi-implicit
Euler, from the same standing start, side by side in one process. Figures are
env-steps per second (one env-step = one world advanced by dt).
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np

from ..io import atomic_write_text
from ..morphology import Morphology, export_mjcf, load_dog
from .flops import flops_per_step
from .machine import machine_info, usable_cores


def warpquad_rate(dog: Morphology, *, worlds: int, steps: int, threads: int | None, device: str = "cpu") -> dict:
    """Time `steps` steps of `worlds` standing dogs in warpquad. Returns steps/s and checks."""
    import warp as wp

    from ..sim.simulator import Simulator

    sim = Simulator(dog, worlds=worlds, device=device, threads=threads)
    sim.set_pd()
    sim.step(20)  # warm-up: first launch, caches
    wp.synchronize_device(sim.device)
    t0 = time.perf_counter()
    sim.step(steps)
    wp.synchronize_device(sim.device)
    wall = time.perf_counter() - t0
    q, _ = sim.get_state()
    ok = bool(not sim.diverged.any() and np.all(np.abs(q[:, 2] - dog.stand_height) < 0.03))
    sim.close()
    return {
        "threads": sim.threads,
        "worlds": worlds,
        "steps": steps,
        "wall_s": wall,
        "env_steps_per_s": worlds * steps / wall,
        "us_per_env_step": wall / (worlds * steps) * 1e6,
        "standing_ok": ok,
    }


def controller_rate(
    dog: Morphology, *, worlds: int, steps: int, threads: int | None, device: str = "cpu", gait: str = "trot"
) -> dict:
    """Time the fused controller + dynamics + recorder (rollout kernel) on `gait`."""
    import warp as wp

    from ..rollout import Rollout

    r = Rollout(dog, gait, worlds=worlds, device=device, threads=threads)
    r.reset(seed=0)
    r.run(0.02, record_hz=100.0)  # warm-up
    r.reset(seed=0)
    wp.synchronize_device(r.sim.device)
    traj = r.run(steps * r.sim.dt, record_hz=100.0)
    wall = traj.wall_s
    r.close()
    return {
        "threads": r.sim.threads,
        "worlds": worlds,
        "steps": steps,
        "wall_s": wall,
        "gait": gait,
        "env_steps_per_s": worlds * steps / wall,
        "us_per_env_step": wall / (worlds * steps) * 1e6,
        "fallen": int(traj.fallen.sum()),
    }


def mujoco_rate(dog: Morphology, *, worlds: int, steps: int, threads: int) -> dict:
    """Time the same rollout in MuJoCo with mujoco.rollout on `threads` threads."""
    import mujoco
    from mujoco import rollout

    m = mujoco.MjModel.from_xml_string(export_mjcf(dog, actuators=True))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state, spec)
    init = np.tile(state, (worlds, 1))
    ctrl = np.zeros((worlds, steps, m.nu))  # position targets 0 = the standing pose (qpos0)
    datas = [mujoco.MjData(m) for _ in range(threads)]
    rollout.rollout(m, datas, init[: min(worlds, 4)], ctrl[: min(worlds, 4), :20])  # warm-up
    t0 = time.perf_counter()
    out, _ = rollout.rollout(m, datas, init, ctrl)
    wall = time.perf_counter() - t0
    z = out[:, -1, 1 + 2]  # state = [time, qpos, ...]: pelvis z
    ok = bool(np.all(np.isfinite(out[:, -1])) and np.all(np.abs(z - dog.stand_height) < 0.03))
    return {
        "threads": threads,
        "worlds": worlds,
        "steps": steps,
        "wall_s": wall,
        "env_steps_per_s": worlds * steps / wall,
        "us_per_env_step": wall / (worlds * steps) * 1e6,
        "standing_ok": ok,
        "solver": str(mujoco.mjtSolver(m.opt.solver)).split(".")[-1],
    }


def cold_compile_seconds(device: str = "cpu") -> float:
    """Compile the simulation kernels from an empty kernel cache, in a fresh process [s]."""
    code = textwrap.dedent(
        f"""
        import tempfile, time, warp as wp
        wp.config.log_level = 30
        wp.config.kernel_cache_dir = tempfile.mkdtemp(prefix="warpquad-cold-")
        wp.init()
        from warpquad.sim import kernels
        t = time.perf_counter()
        wp.load_module(kernels, device={device!r})
        print(time.perf_counter() - t)
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def run(
    *,
    worlds: int = 256,
    seconds: float = 2.0,
    dt: float = 1e-3,
    device: str = "cpu",
    with_mujoco: bool = True,
    cold: bool = True,
    progress=None,
) -> dict:
    """The throughput benchmark. Returns a JSON-ready dict (see results/README.md)."""
    say = progress or (lambda s: None)
    dog = load_dog()
    steps = int(round(seconds / dt))
    cores = usable_cores()
    res = {
        "benchmark": "throughput",
        "scene": "stand under PD",
        "machine": machine_info(device),
        "worlds": worlds,
        "seconds": seconds,
        "dt": dt,
        "steps": steps,
    }
    wq = {}
    if device.startswith("cpu"):
        for th in sorted({1, cores}):
            say(f"warpquad: {worlds} worlds x {steps} steps on {th} thread(s) ...")
            wq[f"threads_{th}"] = warpquad_rate(dog, worlds=worlds, steps=steps, threads=th)
    else:
        say(f"warpquad: {worlds} worlds x {steps} steps on {device} ...")
        wq[device] = warpquad_rate(dog, worlds=worlds, steps=steps, threads=1, device=device)
    res["warpquad"] = wq
    ctl = {}
    if device.startswith("cpu"):
        for th in sorted({1, cores}):
            say(f"warpquad dog + controller (trot): {worlds} worlds x {steps} steps on {th} thread(s) ...")
            ctl[f"threads_{th}"] = controller_rate(dog, worlds=worlds, steps=steps, threads=th)
        res["controller_overhead"] = ctl["threads_1"]["us_per_env_step"] / wq["threads_1"]["us_per_env_step"]
    else:
        ctl[device] = controller_rate(dog, worlds=worlds, steps=steps, threads=1, device=device)
        res["controller_overhead"] = ctl[device]["us_per_env_step"] / wq[device]["us_per_env_step"]
    res["warpquad_controller"] = ctl
    if with_mujoco:
        mj = {}
        for th in sorted({1, cores}):
            say(f"mujoco: {worlds} worlds x {steps} steps on {th} thread(s) ...")
            mj[f"threads_{th}"] = mujoco_rate(dog, worlds=worlds, steps=steps, threads=th)
        res["mujoco"] = mj
    fl = flops_per_step(dog)
    res["flops_per_step"] = fl["total"]
    res["flops_by_pass"] = fl["by_pass"]
    if device.startswith("cpu"):
        one = wq["threads_1"]
        res["warpquad_gflops_per_core"] = fl["total"] / (one["us_per_env_step"] * 1e-6) / 1e9
    if with_mujoco and device.startswith("cpu"):
        res["ratio_vs_mujoco_per_core"] = (
            wq["threads_1"]["env_steps_per_s"] / res["mujoco"]["threads_1"]["env_steps_per_s"]
        )
        res["ratio_vs_mujoco_all_cores"] = (
            wq[f"threads_{cores}"]["env_steps_per_s"] / res["mujoco"][f"threads_{cores}"]["env_steps_per_s"]
        )
    elif with_mujoco:
        res["ratio_vs_mujoco_all_cores"] = (
            wq[device]["env_steps_per_s"] / res["mujoco"][f"threads_{cores}"]["env_steps_per_s"]
        )
    if cold:
        say("cold-start compile of the simulation kernels ...")
        res["cold_compile_s"] = cold_compile_seconds("cpu")
    return res


def format_report(res: dict) -> str:
    """A readable table of a throughput result."""
    m = res["machine"]
    lines = [
        f"warpquad throughput: {res['scene']}, {res['worlds']} worlds, dt {res['dt'] * 1e3:g} ms, "
        f"{res['seconds']:g} s simulated",
        f"machine: {m['cpu']} ({m['cores']} cores), warp {m['warp']}, mujoco {m.get('mujoco')}, commit {m['commit']}",
        "",
        f"{'engine':<10} {'threads':>8} {'env-steps/s':>13} {'us/env-step':>12} {'standing':>9}",
    ]
    for eng in ("warpquad", "mujoco"):
        for key, r in res.get(eng, {}).items():
            lines.append(
                f"{eng:<10} {key.replace('threads_', ''):>8} {r['env_steps_per_s']:>13,.0f} "
                f"{r['us_per_env_step']:>12.2f} {'ok' if r['standing_ok'] else 'FAILED':>9}"
            )
    for key, r in res.get("warpquad_controller", {}).items():
        lines.append(
            f"{'+control':<10} {key.replace('threads_', ''):>8} {r['env_steps_per_s']:>13,.0f} "
            f"{r['us_per_env_step']:>12.2f} {'(trot)':>9}"
        )
    lines.append("")
    if "controller_overhead" in res:
        lines.append(
            f"dog + controller: {res['controller_overhead']:.2f}x the physics-only time per env-step "
            "(target: within 1.3x)"
        )
    if "ratio_vs_mujoco_per_core" in res:
        lines.append(
            f"ratio vs MuJoCo: {res['ratio_vs_mujoco_per_core']:.2f}x per core, "
            f"{res['ratio_vs_mujoco_all_cores']:.2f}x on all cores"
        )
    elif "ratio_vs_mujoco_all_cores" in res:
        lines.append(f"ratio vs MuJoCo (all CPU cores): {res['ratio_vs_mujoco_all_cores']:.2f}x")
    lines.append(f"floating-point work: {res['flops_per_step']:,} flops per env-step (counted)")
    if "warpquad_gflops_per_core" in res:
        lines.append(f"achieved: {res['warpquad_gflops_per_core']:.2f} GFLOP/s on one core")
    if "cold_compile_s" in res:
        lines.append(f"cold-start kernel compile: {res['cold_compile_s']:.1f} s")
    return "\n".join(lines)


def write_results(res: dict, out_dir: Path) -> list[Path]:
    """Write throughput.json and throughput.md under out_dir (atomically)."""
    return [
        atomic_write_text(out_dir / "throughput.json", json.dumps(res, indent=2) + "\n"),
        atomic_write_text(out_dir / "throughput.md", "```\n" + format_report(res) + "\n```\n"),
    ]
