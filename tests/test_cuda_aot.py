"""The kernels compile for the GPU (sm_90) here, without one (Warp's bundled NVRTC): the
physics module and the fused rollout kernel (controller, features, recorder).

The artifacts go to a folder beside Warp's kernel cache, named by each module's content
hash, so a warm cache skips a module that has not changed and any change recompiles."""

import importlib
from pathlib import Path

import pytest
import warp as wp

from warpquad.sim import kernels

rollout_module = importlib.import_module("warpquad.rollout")  # the module (the package exports the function)


@pytest.mark.parametrize("module", [kernels, rollout_module], ids=["physics", "rollout"])
def test_kernels_compile_for_cuda(module):
    wp.init()
    out = Path(wp.config.kernel_cache_dir) / "warpquad_aot_sm90"
    paths = wp.compile_aot_module(module, arch=90, module_dir=str(out))
    assert paths and all(p.exists() and p.stat().st_size > 0 for p in paths)
    assert any(str(p).endswith(".cubin") or str(p).endswith(".ptx") for p in paths)
