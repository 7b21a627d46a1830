"""The CUDA kernels compile without a GPU: Warp's NVRTC turns them into PTX for sm_90 on any machine
(``wp.compile_aot_module``), so a CUDA-only code path that does not compile fails here, on the CPU
suite, not on the first GPU call.  The PTX also shows what the hardware is asked to do: the scattered
gathers of a neighbour's position and the step's per-particle position and velocity accesses are
single vector loads and stores (``kernels.load2_f32`` / ``store2_f32`` and their float64 twins),
where ``a[i]`` of an element-aligned Warp vec2 compiles to two scalar accesses."""

import collections
import re

import pytest
import warp as wp

from warplane import kernels as K

pytestmark = pytest.mark.slow  # NVRTC compiles for seconds a module


@pytest.fixture(scope="module")
def ptx_accesses(tmp_path_factory):
    """module -> {instruction: count} of the global loads and stores in its sm_90 PTX, each module
    compiled once for all the tests of this file."""
    out = tmp_path_factory.mktemp("ptx")
    cache = {}

    def accesses(module):
        if module.name not in cache:
            try:
                paths = wp.compile_aot_module(module, arch=90, module_dir=str(out / str(len(cache))), use_ptx=True)
            except RuntimeError as e:  # a Warp built without CUDA (the PyPI wheel has NVRTC)
                if "nvrtc" in str(e).lower() or "without cuda" in str(e).lower():
                    pytest.skip(f"this Warp cannot compile CUDA here: {e}")
                raise
            ptx = [p for p in paths if str(p).endswith(".ptx")]
            assert ptx, paths
            text = ptx[0].read_bytes().decode("latin-1")
            cache[module.name] = collections.Counter(re.findall(r"(?:ld|st)\.global(?:\.nc)?\.[a-z0-9.]+", text))
        return cache[module.name]

    return accesses


@pytest.mark.parametrize("dtype, v2, scalar", [(wp.float32, "ld.global.v2.f32", "ld.global.f32"),
                                               (wp.float64, "ld.global.v2.f64", "ld.global.f64")])
def test_cuda_step_build_and_blocks_compile_with_vector_gathers(dtype, v2, scalar, ptx_accesses):
    k = K.get_kernels(dtype, "wca")
    step = ptx_accesses(k.step.module)
    build = ptx_accesses(k.build_list_cells.module)
    blocks = ptx_accesses(K.get_block_kernel(k, 256).module)
    # the step's full-row loop gathers 4 neighbours an iteration (4 vector loads), and x_i (read once
    # for the row sum and the drift), v, x_build are one vector load each; its scalar loads are V0,
    # a_x, a_y
    assert step.get(v2, 0) >= 7, step
    assert step.get(v2.replace("ld.", "st."), 0) >= 2, step  # v_{n+1/2} and x_{n+1}
    assert build.get(v2, 0) >= 1, build
    assert blocks.get(v2, 0) >= 8, blocks
    # with a[i] each vec2 access is two scalar loads: the row loop alone would add >= 8
    assert step.get(scalar, 0) < 8, step


def test_cuda_kernels_of_every_potential_compile(ptx_accesses):
    for pot in ("lj", "yukawa"):
        k = K.get_kernels(wp.float32, pot)
        assert ptx_accesses(k.step.module)["ld.global.v2.f32"] >= 4


def test_every_cuda_kernel_compiles(ptx_accesses):
    """Every kernel the engine launches on CUDA (float32, WCA), their tag-ordered twins, the spatial
    sort's and the replica blocks in clusters (sm_90 ``barrier.cluster``) compile to PTX."""
    from warplane.sorting import get_sort_kernels

    k = K.get_kernels(wp.float32, "wca")
    modules = {v.module for v in vars(k).values() if isinstance(v, wp.Kernel)}
    modules |= {v.module for v in vars(k.by_tag).values() if isinstance(v, wp.Kernel)}  # after a sort
    modules |= {kern.module for kern in get_sort_kernels(wp.float32)}
    modules.add(K.get_block_kernel(k, 128, cluster=2).module)
    modules.add(K.get_block_kernel(k, 128, cluster=2, by_tag=True).module)
    assert len(modules) >= 20
    for m in sorted(modules, key=lambda m: m.name):
        ptx_accesses(m)


def _ptx_and_meta(module, out):
    import json

    try:
        paths = wp.compile_aot_module(module, arch=90, module_dir=str(out), use_ptx=True)
    except RuntimeError as e:
        if "nvrtc" in str(e).lower() or "without cuda" in str(e).lower():
            pytest.skip(f"this Warp cannot compile CUDA here: {e}")
        raise
    ptx = next(p for p in paths if str(p).endswith(".ptx")).read_bytes().decode("latin-1")
    meta = json.loads(next(out.glob("*.meta")).read_text())
    return ptx, list(meta.values()), next(out.glob("*.cu")).read_text()


def test_block_kernel_gathers_from_global_memory_and_takes_its_register_budget(tmp_path):
    """The replica blocks' force loop gathers the neighbours from global memory (no shared-memory
    vector loads, no dynamic shared memory asked for); ``regs`` compiles the kernel with
    ``__maxnreg__`` instead of ``__launch_bounds__``."""
    k = K.get_kernels(wp.float32, "wca")
    ptx, smem, _ = _ptx_and_meta(K.get_block_kernel(k, 1024, cluster=2).module, tmp_path / "plain")
    assert not re.findall(r"ld\.shared\.v2\.f32", ptx) and smem == [0]
    ptx, _, _ = _ptx_and_meta(K.get_block_kernel(k, 1024, cluster=2, regs=64).module, tmp_path / "regs")
    assert ".maxnreg 64" in ptx and ".maxntid" not in ptx     # __maxnreg__ instead of __launch_bounds__


def test_a_cluster_raises_its_rebuild_flag_through_the_barrier_and_one_block_through_global_memory(tmp_path):
    """On a cluster the replica's rebuild flag is each block's ``__syncthreads_or`` (``bar.red.or``),
    raised into every block's shared flags (``mapa`` + ``st.shared::cluster.u32``) and read from its own
    after the cluster barrier; one block a replica keeps the global flag, read after ``bar.sync``
    (kernels.cluster_flag, docs/performance.md 2026-12-25)."""
    k = K.get_kernels(wp.float32, "wca")
    ptx, _, _ = _ptx_and_meta(K.get_block_kernel(k, 416, cluster=16).module, tmp_path / "c16")
    assert "bar.red.or" in ptx and re.findall(r"st\.shared::cluster\.u32", ptx) and "mapa.shared::cluster" in ptx
    assert "barrier.cluster.arrive.release" in ptx and "barrier.cluster.wait.acquire" in ptx
    ptx, _, _ = _ptx_and_meta(K.get_block_kernel(k, 928, cluster=1).module, tmp_path / "c1")
    assert "bar.red.or" not in ptx and "shared::cluster" not in ptx and "barrier.cluster" not in ptx


def test_block_kernel_register_budget_reaches_the_cubin():
    """``regs`` is what the compiled block kernel gets, and more registers spill less: with 64 a
    thread (all a block of 1024 threads may have) the float32 kernel's stack frame is a few words (24
    bytes since the grouped row build; none before), with 32 well over a hundred bytes (tests/cubin.py
    reads them from the cubin)."""
    import cubin as probe
    k = K.get_kernels(wp.float32, "wca")
    try:
        r64 = probe.kernel_resources(K.get_block_kernel(k, 1024, cluster=2, regs=64).module)
    except RuntimeError as e:
        if "nvrtc" in str(e).lower() or "without cuda" in str(e).lower():
            pytest.skip(f"this Warp cannot compile CUDA here: {e}")
        raise
    r32 = probe.kernel_resources(K.get_block_kernel(k, 1024, cluster=2, regs=32).module)
    assert r64["registers"] == 64 and r32["registers"] == 32
    assert r64.get("frame_bytes", 0) <= 32 < 100 <= r32.get("frame_bytes", 0)
    r48 = probe.kernel_resources(K.get_block_kernel(k, 1024, cluster=2, regs=48).module)
    assert r48["registers"] == 48
