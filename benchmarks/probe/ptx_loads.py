"""Count the global loads in the sm_90 PTX of a warplane tree's float32 WCA kernels (step, cell-list
build, replica blocks), compiled by Warp's NVRTC without a GPU (docs/performance.md, session 15).

    python benchmarks/probe/ptx_loads.py TREE OUTDIR      # TREE: a checkout or git worktree of warplane
"""
import collections
import re
import sys

import warp as wp

wp.config.quiet = True
tree, out = sys.argv[1], sys.argv[2]
sys.path.insert(0, tree)
from warplane import kernels as K  # noqa: E402

assert K.__file__.startswith(tree), K.__file__
k = K.get_kernels(wp.float32, "wca")
for name, module in (("step", k.step.module), ("build_list_cells", k.build_list_cells.module),
                     ("run_blocks", K.get_block_kernel(k, 256).module)):
    paths = wp.compile_aot_module(module, arch=90, module_dir=f"{out}/{name}", use_ptx=True)
    text = open([p for p in paths if str(p).endswith(".ptx")][0], "rb").read()
    print(name, dict(collections.Counter(m.decode() for m in re.findall(rb"ld\.global\.[a-z0-9.]+", text))))
