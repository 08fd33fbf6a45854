"""The simulation kernels compile for the GPU (sm_90) here, without one (Warp's NVRTC)."""

import warp as wp

from warpquad.sim import kernels


def test_kernels_compile_for_cuda(tmp_path):
    wp.init()
    paths = wp.compile_aot_module(kernels, arch=90, module_dir=str(tmp_path))
    assert paths and all(p.exists() and p.stat().st_size > 0 for p in paths)
    assert any(str(p).endswith(".cubin") or str(p).endswith(".ptx") for p in paths)
