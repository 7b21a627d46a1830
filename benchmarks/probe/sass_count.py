"""Static sm_90 SASS instruction counts of warplane's hot CUDA kernels, without a GPU: Warp's NVRTC
compiles each module to a cubin here (as cubin_regs.py does) and ``nvdisasm`` disassembles it.  Prints
each kernel's instruction count and, for every loop (a backward branch), its body's count and how many
``MUFU.RCP`` it holds -- the force loop's round of four slots has four (one 1/r^2 a pair), the cell scan
of the list build none.  A change that only moves addresses (kernels.ldi2 and friends) shows here
before any GPU time is spent; whether it pays is for the GPU (docs/performance.md, session 23).

    pip install nvidia-cuda-nvdisasm        # or NVDISASM=/path/to/nvdisasm
    python benchmarks/probe/sass_count.py [--precision float32] [--loops] [--shapes]
"""
import argparse
import glob
import os
import re
import shutil
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
import warp as wp  # noqa: E402

wp.config.log_level = wp.LOG_WARNING
from warplane import kernels as K  # noqa: E402

INSTR = re.compile(r"\s*/\*[0-9a-f]+\*/\s+(@!?U?P\w+\s+)?([A-Z][A-Z0-9_.]*)")
LABEL = re.compile(r"^(\.L_x_\d+):")
BRANCH = re.compile(r"BRA\s+`\((\.L_x_\d+)\)")


def nvdisasm() -> str | None:
    """The nvdisasm executable: $NVDISASM, PATH, or the pip package nvidia-cuda-nvdisasm."""
    if os.environ.get("NVDISASM"):
        return os.environ["NVDISASM"]
    if shutil.which("nvdisasm"):
        return shutil.which("nvdisasm")
    for p in sys.path:
        hits = glob.glob(os.path.join(p, "nvidia", "*", "bin", "nvdisasm")) + glob.glob(
            os.path.join(p, "nvidia", "cuda_nvdisasm", "bin", "nvdisasm"))
        if hits:
            return hits[0]
    return None


def sass(module, tool: str) -> list[str]:
    """The disassembly of ``module``'s sm_90 cubin, one line a row."""
    paths = wp.compile_aot_module(module, arch=90, module_dir=tempfile.mkdtemp(), use_ptx=False)
    cubin = next(str(p) for p in paths if str(p).endswith(".cubin"))
    return subprocess.run([tool, "-c", cubin], capture_output=True, text=True, check=True).stdout.splitlines()


def count(lines: list[str]) -> dict:
    """Instructions, and (start line, instructions, MUFU.RCP) of each loop body, innermost first."""
    labels = {m.group(1): n for n, line in enumerate(lines) if (m := LABEL.match(line))}
    is_instr = [bool(INSTR.match(line)) for line in lines]
    loops = []
    for n, line in enumerate(lines):
        m = BRANCH.search(line)
        if m and labels.get(m.group(1), n) < n:
            a = labels[m.group(1)]
            loops.append((a, sum(is_instr[a:n + 1]), sum("MUFU.RCP" in x for x in lines[a:n + 1])))
    return {"instructions": sum(is_instr), "loops": sorted(loops, key=lambda t: t[1])}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--precision", default="float32")
    ap.add_argument("--loops", action="store_true", help="list every loop body, not only the force loop's")
    ap.add_argument("--shapes", action="store_true",
                    help="also the block kernel at the shapes runs take (blocks.block_size: 1024 and 800 threads, "
                         "clusters of 1, 2 and 8, the default register budget), with their local-memory stores")
    a = ap.parse_args()
    tool = nvdisasm()
    if tool is None:
        print("nvdisasm not found: pip install nvidia-cuda-nvdisasm, or set NVDISASM")
        return 2
    k = K.get_kernels(wp.float32 if a.precision == "float32" else wp.float64, "wca")
    kernels = [("step", k.step.module), ("build_list_cells", k.build_list_cells.module),
               ("run_blocks 1024 x 2, 64 registers", K.get_block_kernel(k, 1024, cluster=2, regs=64).module)]
    if a.shapes:
        kernels += [(f"run_blocks {bd} x {cl}", K.get_block_kernel(k, bd, cluster=cl).module)
                    for bd, cl in ((1024, 1), (1024, 2), (800, 8), (800, 1), (416, 16), (928, 1), (800, 2))]
    print(f"{'kernel':<36} {'instructions':>12}  force-loop round (4 x MUFU.RCP)  local stores (STL)")
    for name, module in kernels:
        lines = sass(module, tool)
        c = count(lines)
        force = [n for _, n, rcp in c["loops"] if rcp == 4]
        spills = sum(bool(re.search(r"\bSTL", x)) for x in lines)
        print(f"{name:<36} {c['instructions']:>12}  {min(force) if force else '-':>31}  {spills:>18}")
        if a.loops:
            for start, n, rcp in c["loops"]:
                print(f"    loop at line {start:>6}: {n:>5} instructions, {rcp} MUFU.RCP")
    return 0


if __name__ == "__main__":
    sys.exit(main())
