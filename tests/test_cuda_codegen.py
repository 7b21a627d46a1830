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
    # the step's full-row loop gathers 4 neighbours an iteration (4 vector loads), and x_i, v, x_build
    # are one vector load each; its scalar loads are V0, a_x, a_y (and x_i in the rare NaN branch)
    assert step.get(v2, 0) >= 8, step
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
    """Every kernel the engine launches on CUDA (float32, WCA), the spatial sort's and the replica
    blocks in clusters (sm_90 ``barrier.cluster``) compile to PTX."""
    from warplane.sorting import get_sort_kernels

    k = K.get_kernels(wp.float32, "wca")
    modules = {v.module for v in vars(k).values() if isinstance(v, wp.Kernel)}
    modules |= {kern.module for kern in get_sort_kernels(wp.float32)}
    modules.add(K.get_block_kernel(k, 128, cluster=2).module)
    modules.add(K.get_block_kernel(k, 1024, cluster=2, smem=6400).module)
    assert len(modules) >= 15
    for m in sorted(modules, key=lambda m: m.name):
        ptx_accesses(m)


@pytest.mark.parametrize("dtype, c", [(wp.float32, "f32"), (wp.float64, "f64")])
def test_block_kernel_gathers_from_shared_memory_it_reserves(dtype, c, tmp_path):
    """With ``smem`` the replica blocks' force loop reads the neighbours from shared memory (vector
    loads), the copy is refilled by vector stores, and the kernel's metadata asks Warp for the dynamic
    shared memory of ``smem`` positions (which Warp opts in at load), compiled for 1024 threads a block."""
    import json

    k = K.get_kernels(dtype, "wca")
    m = K.get_block_kernel(k, 1024, cluster=2, smem=6400).module
    try:
        paths = wp.compile_aot_module(m, arch=90, module_dir=str(tmp_path), use_ptx=True)
    except RuntimeError as e:
        if "nvrtc" in str(e).lower() or "without cuda" in str(e).lower():
            pytest.skip(f"this Warp cannot compile CUDA here: {e}")
        raise
    ptx = next(p for p in paths if str(p).endswith(".ptx")).read_bytes().decode("latin-1")
    assert len(re.findall(rf"ld\.shared\.v2\.{c}", ptx)) >= 4       # the four gathers of the row loop
    assert len(re.findall(rf"st\.shared\.v2\.{c}", ptx)) >= 1
    meta = json.loads(next(tmp_path.glob("*.meta")).read_text())
    assert list(meta.values()) == [6400 * 2 * wp.types.type_size_in_bytes(dtype)]
    assert "#define WP_TILE_BLOCK_DIM 1024" in next(tmp_path.glob("*.cu")).read_text()
    plain = K.get_block_kernel(k, 1024, cluster=2).module   # smem = 0: no shared gathers, no reservation
    paths = wp.compile_aot_module(plain, arch=90, module_dir=str(tmp_path / "plain"), use_ptx=True)
    ptx = next(p for p in paths if str(p).endswith(".ptx")).read_bytes().decode("latin-1")
    assert not re.findall(rf"ld\.shared\.v2\.{c}", ptx)
