"""What machine a benchmark ran on: CPU model, cores, versions, commit."""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path


def cpu_model() -> str:
    """The CPU's model name (from /proc/cpuinfo on Linux)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def usable_cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        return os.cpu_count() or 1


def git_commit() -> str:
    """The repository's HEAD commit (short), with "-dirty" where tracked files differ from
    it (a result measured on uncommitted changes must not pass for HEAD's), or 'unknown'."""
    try:
        root = Path(__file__).resolve().parents[2]

        def git(*args):
            return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=5)

        head = git("rev-parse", "--short", "HEAD").stdout.strip()
        if not head:
            return "unknown"
        dirty = git("status", "--porcelain", "--untracked-files=no").stdout.strip()
        return head + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def machine_info(device: str = "cpu") -> dict:
    """CPU model, cores, platform, Python/Warp/MuJoCo versions, commit, device."""
    import numpy
    import warp

    info = {
        "cpu": cpu_model(),
        "cores": usable_cores(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "warp": warp.__version__,
        "commit": git_commit(),
        "device": device,
    }
    try:
        import mujoco

        info["mujoco"] = mujoco.__version__
    except ImportError:
        info["mujoco"] = None
    if device.startswith("cuda"):
        try:
            info["gpu"] = warp.get_device(device).name
        except Exception:
            info["gpu"] = "unknown"
    return info
