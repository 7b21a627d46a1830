"""The CPU list build written as plain C++ (a ``wp.func_native`` snippet) against warplane's Warp kernel
(``kernels.build_cells_serial``), at the bench state of ``build_probe.py`` (L = 80, float64, N = 6400,
after 1000 steps from seed 0): is Warp's generated code far from what plain C++ gives, and where does
the build's time go?

    python benchmarks/probe/native_build_probe.py [--reps 100] [--rounds 3] [--variant NAME ...]

Variants of the C++ build (each checked first: every row, count, first-j > i position, reference
position, cell list and status word equal to the Warp kernel's, or it says so):
  plain        the same algorithm as build_cells_serial, line for line (cells wrapped with %)
  nowrap       + the cell wrap by compare and add instead of %
  branchfree   + the row append without a branch (always store, count the hit)
and, to split the time (not builds: their rows are not checked):
  bin-only     the binning pass alone
  scan-only    + the 3 x 3 cells' tail scans, no distance test
  count-only   + the distance tests, counted, no row stores, sort or scatter
Prints process CPU time per build (best and median of 5 blocks), the Warp kernel and the variants
alternated, `rounds` times.
"""
import argparse

import numpy as np
import warp as wp

from cpu_profile import bench_params, timed  # this folder is on sys.path when run as a script

import warplane as wl
from warplane import _warp
from warplane.kernels import ST_CELL_MAXCOUNT, ST_CELL_OVERFLOW, ST_MAXCOUNT, ST_OVERFLOW

_SNIPPET = r"""
#pragma clang fp contract(off)
typedef double real;
const int n = x.shape[0];
const int cap = nbr.shape[0];
const int ccap = cell_members.shape[1];
const real r2max = r_list * r_list;
const real h = real(0.5) * L;
char* xp = reinterpret_cast<char*>(x.data); const size_t xs = size_t(x.strides[0]);
char* bp = reinterpret_cast<char*>(x_build.data); const size_t bs = size_t(x_build.strides[0]);
const int* gp = group.data;
int* cc = cell_count.data;
char* cm = reinterpret_cast<char*>(cell_members.data);
const size_t cm0 = size_t(cell_members.strides[0]), cm1 = size_t(cell_members.strides[1]);
char* nb = reinterpret_cast<char*>(nbr.data); const size_t n0 = size_t(nbr.strides[0]), n1 = size_t(nbr.strides[1]);
int* cnt = nbr_count.data; int* fst = nbr_first.data; int* st = status.data;
#define XP(i) (reinterpret_cast<const real*>(xp + size_t(i) * xs))
#define CM(c, s) (*reinterpret_cast<int*>(cm + size_t(c) * cm0 + size_t(s) * cm1))
#define NB(k, i) (*reinterpret_cast<int*>(nb + size_t(k) * n0 + size_t(i) * n1))
int cellmax = st[@CELL_MAXCOUNT@];
for (int i = 0; i < n; ++i) {
    const real* xi = XP(i);
    int cx = static_cast<int>(xi[0] / cell_width); cx = cx < 0 ? 0 : (cx > dims - 1 ? dims - 1 : cx);
    int cy = static_cast<int>(xi[1] / cell_width); cy = cy < 0 ? 0 : (cy > dims - 1 ? dims - 1 : cy);
    const int c = (gp[i] * dims + cy) * dims + cx;
    const int slot = cc[c]++;
    if (slot < ccap) CM(c, slot) = i; else st[@CELL_OVERFLOW@] = 1;
    if (slot + 1 > cellmax) cellmax = slot + 1;
    cnt[i] = 0;
}
st[@CELL_MAXCOUNT@] = cellmax;
@BIN_ONLY@
for (int i = 0; i < n; ++i) {
    const real* xi = XP(i);
    const real x0 = xi[0], x1 = xi[1];
    const int c0 = cnt[i];
    int c = c0;
    int cx = static_cast<int>(x0 / cell_width); cx = cx < 0 ? 0 : (cx > dims - 1 ? dims - 1 : cx);
    int cy = static_cast<int>(x1 / cell_width); cy = cy < 0 ? 0 : (cy > dims - 1 ? dims - 1 : cy);
    const int base = gp[i] * dims * dims;
    for (int oy = -1; oy < 2; ++oy) {
        @WRAP_Y@
        for (int ox = -1; ox < 2; ++ox) {
            @WRAP_X@
            const int cell = base + yy * dims + xx;
            for (int s = (cc[cell] < ccap ? cc[cell] : ccap) - 1; s >= 0; --s) {
                const int j = CM(cell, s);
                if (j <= i) break;
                @SCAN_ONLY@
                const real* xj = XP(j);
                real dx = x0 - xj[0];
                dx = dx > h ? dx - L : (dx < -h ? dx + L : dx);
                real dy = x1 - xj[1];
                dy = dy > h ? dy - L : (dy < -h ? dy + L : dy);
                const real dx2 = dx * dx;
                const real dy2 = dy * dy;
                const real r2 = dx2 + dy2;
                @APPEND@
            }
        }
    }
    const int m = @ROW_END@;
    for (int a = c0 + 1; a < m; ++a) {
        const int key = NB(a, i);
        int b = a - 1;
        while (b >= c0 && NB(b, i) > key) { NB(b + 1, i) = NB(b, i); --b; }
        NB(b + 1, i) = key;
    }
    cnt[i] = c;
    fst[i] = c0 < cap ? c0 : cap;
    for (int k = c0; k < m; ++k) {
        const int j = NB(k, i);
        const int cj = cnt[j];
        if (cj < cap) NB(cj, j) = i;
        cnt[j] = cj + 1;
    }
}
int maxc = st[@MAXCOUNT@];
for (int i = 0; i < n; ++i) {
    const int c = cnt[i];
    real* b = reinterpret_cast<real*>(bp + size_t(i) * bs);
    const real* xi = XP(i);
    b[0] = xi[0]; b[1] = xi[1];
    if (c > cap) st[@OVERFLOW@] = 1;
    if (c > maxc) maxc = c;
}
st[@MAXCOUNT@] = maxc;
#undef XP
#undef CM
#undef NB
"""
_MOD = ("const int yy = (cy + oy + dims) % dims;", "const int xx = (cx + ox + dims) % dims;")
_CMP = ("int yy = cy + oy; yy = yy < 0 ? yy + dims : (yy >= dims ? yy - dims : yy);",
        "int xx = cx + ox; xx = xx < 0 ? xx + dims : (xx >= dims ? xx - dims : xx);")
_APPEND = "if (r2 < r2max) { if (c < cap) NB(c, i) = j; ++c; }"
_APPEND_BRANCHFREE = "NB(c < cap ? c : cap - 1, i) = c < cap ? j : NB(cap - 1, i); c += (r2 < r2max);"
_FULL = dict(BIN_ONLY="", SCAN_ONLY="", APPEND=_APPEND, ROW_END="c < cap ? c : cap")
#: variant -> (wrap, pieces); the last three stop early and are timings of parts, not builds
VARIANTS = {
    "plain": (_MOD, _FULL),
    "nowrap": (_CMP, _FULL),
    "branchfree": (_CMP, dict(_FULL, APPEND=_APPEND_BRANCHFREE)),
    "bin-only": (_MOD, dict(_FULL, BIN_ONLY="if (dims > 0) return;")),
    "scan-only": (_MOD, dict(_FULL, SCAN_ONLY="++c; continue;", ROW_END="c0")),
    "count-only": (_MOD, dict(_FULL, APPEND="c += (r2 < r2max);", ROW_END="c0")),
}
BUILDS = ("plain", "nowrap", "branchfree")


def snippet(variant: str) -> str:
    (wrap_y, wrap_x), pieces = VARIANTS[variant]
    s = _SNIPPET.replace("@WRAP_Y@", wrap_y).replace("@WRAP_X@", wrap_x)
    for k, v in pieces.items():
        s = s.replace(f"@{k}@", v)
    for name, value in (("CELL_MAXCOUNT", ST_CELL_MAXCOUNT), ("CELL_OVERFLOW", ST_CELL_OVERFLOW),
                        ("MAXCOUNT", ST_MAXCOUNT), ("OVERFLOW", ST_OVERFLOW)):
        s = s.replace(f"@{name}@", str(int(value)))
    return s


def native_kernel(variant: str):
    """A one-thread kernel calling the variant's snippet (float64 arrays, build_cells_serial's arguments)."""
    @wp.func_native(snippet(variant))
    def build(x: wp.array(dtype=wp.vec2d), group: wp.array(dtype=int), dims: int, cell_width: wp.float64,
              cell_count: wp.array(dtype=int), cell_members: wp.array2d(dtype=int), L: wp.float64,
              r_list: wp.float64, nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
              nbr_first: wp.array(dtype=int), x_build: wp.array(dtype=wp.vec2d), status: wp.array(dtype=int)):
        ...

    @wp.kernel(enable_backward=False, module="unique")
    def k(x: wp.array(dtype=wp.vec2d), group: wp.array(dtype=int), dims: int, cell_width: wp.float64,
          cell_count: wp.array(dtype=int), cell_members: wp.array2d(dtype=int), L: wp.float64,
          r_list: wp.float64, nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
          nbr_first: wp.array(dtype=int), x_build: wp.array(dtype=wp.vec2d), status: wp.array(dtype=int)):
        build(x, group, dims, cell_width, cell_count, cell_members, L, r_list, nbr, nbr_count, nbr_first,
              x_build, status)
    return k


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--variant", nargs="*", default=list(VARIANTS), choices=list(VARIANTS))
    a = ap.parse_args()
    _warp.init()
    e = wl.Simulation(bench_params(), seed=0).run(1000).engine
    nl = e._nlist
    x = e._x[e._parity]
    d = nl.k.dtype

    def warp_build():
        nl.launch_build(x, e._rebuild, e._status)

    def native(kernel):
        def run():
            nl.cell_count.zero_()
            wp.launch(kernel, dim=1, device="cpu",
                      inputs=[x, nl.groups, nl.dims, d(nl.cell_width), nl.cell_count, nl.cell_members,
                              d(nl.L), d(nl.r_list), nl.nbr, nl.count, nl.first, nl.x_build, e._status])
            wp.launch(nl.k.clear_rebuild, dim=1, inputs=[e._rebuild], device="cpu")
        return run

    def outputs():
        return [arr.numpy().copy() for arr in (nl.nbr, nl.count, nl.first, nl.x_build, nl.cell_count,
                                               nl.cell_members, e._status)]

    warp_build()
    ref = outputs()
    fns = {"warp": warp_build}
    for v in a.variant:
        fns[v] = native(native_kernel(v))
        if v in BUILDS:
            nl.nbr.fill_(-7)
            nl.count.zero_()
            nl.first.zero_()
            nl.x_build.zero_()
            fns[v]()
            out = outputs()
            cnt = ref[1]
            rows = all(np.array_equal(ref[0][:cnt[i], i], out[0][:cnt[i], i]) for i in range(cnt.size))
            same = rows and all(np.array_equal(p, q) for p, q in zip(ref[1:], out[1:]))
            print(f"{v}: {'the same list as build_cells_serial' if same else 'DIFFERS from build_cells_serial'}")
    print(f"entries {int(ref[1].sum())}, N = {ref[1].size}")
    for r in range(a.rounds):
        for name, fn in fns.items():
            b = timed(fn, a.reps, 5)
            print(f"round {r}  {name:<11} process CPU us per build: best {b[2] * 1e6:7.0f} median {b[3] * 1e6:7.0f}",
                  flush=True)


if __name__ == "__main__":
    main()
