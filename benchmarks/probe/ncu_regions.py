"""Where a kernel's time goes, by loop: Nsight Compute's per-instruction warp-state samples of one
launch, summed over each loop of its SASS (a backward branch) and over its barriers.

    ncu --kernel-name regex:run_blocks --launch-skip 10 --launch-count 1 --section SourceCounters \\
        --section WarpStateStats -o prof python3 script.py
    ncu --import prof.ncu-rep --page source --csv --print-source sass > prof.csv
    python benchmarks/probe/ncu_regions.py prof.csv [--min 0.01]

Prints, for every loop holding at least ``--min`` of the samples: its instructions (static), its share
of the samples and of the executed warp instructions, the MUFU.RCP it holds (the force loop's round of
four slots has four), and its leading stall reasons; then the samples at barrier instructions.  In the
replica-block kernel the step's particle loop is the one with six MUFU.RCP (four in the force round,
two in the implicit kick), the list build's row loop the largest one with none in its cell scan.
"""
from __future__ import annotations

import argparse
import csv
import gzip
import re
import sys

BRANCH = re.compile(r"\bBRA(?:\.\w+)*\s+(?:\w+,\s*)?(0x[0-9a-f]+)")
BARRIER = ("UCGABAR_WAIT", "UCGABAR_ARV", "BAR.SYNC", "MEMBAR", "BAR.RED", "BAR.ARV")


def load(path: str) -> tuple[list[str], list[dict]]:
    """(header, rows) of an ncu source-page CSV (plain or .gz); the first line names the kernel."""
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as fh:
        lines = list(csv.reader(fh))
    start = next(k for k, r in enumerate(lines) if r and r[0] == "Address")
    hdr = lines[start]
    return hdr, [dict(zip(hdr, r)) for r in lines[start + 1:] if len(r) == len(hdr)]


def num(x: str) -> float:
    try:
        return float(x.replace(",", ""))
    except (AttributeError, ValueError):
        return 0.0


def regions(rows: list[dict]) -> dict:
    """Loops (start, end index, instructions, RCP, samples, executed) and totals."""
    addr = [int(r["Address"], 16) for r in rows]
    at = {a: k for k, a in enumerate(addr)}
    samples = [num(r["Warp Stall Sampling (All Samples)"]) for r in rows]
    executed = [num(r["Instructions Executed"]) for r in rows]
    loops = []
    for k, r in enumerate(rows):
        m = BRANCH.search(r["Source"])
        if m:
            t = int(m.group(1), 16)
            if t <= addr[k] and t in at:
                a = at[t]
                loops.append((a, k, k - a + 1, sum("MUFU.RCP" in rows[x]["Source"] for x in range(a, k + 1)),
                              sum(samples[a:k + 1]), sum(executed[a:k + 1])))
    bar = sum(s for s, r in zip(samples, rows) if any(b in r["Source"] for b in BARRIER))
    return {"loops": loops, "samples": sum(samples), "executed": sum(executed), "barrier_samples": bar}


def stalls(rows: list[dict], a: int, b: int, top: int = 4) -> str:
    keys = [h for h in rows[0] if h.startswith("stall_") and "Not Issued" not in h]
    tot = {h: sum(num(rows[k][h]) for k in range(a, b + 1)) for h in keys}
    s = sum(tot.values()) or 1.0
    return ", ".join(f"{h[6:]} {v / s:.0%}" for h, v in sorted(tot.items(), key=lambda t: -t[1])[:top])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv", help="ncu --page source --csv --print-source sass output (.csv or .csv.gz)")
    ap.add_argument("--min", type=float, default=0.01, help="smallest share of the samples a loop shown must hold")
    a = ap.parse_args(argv)
    hdr, rows = load(a.csv)
    if not rows or "Warp Stall Sampling (All Samples)" not in hdr:
        print(f"{a.csv}: no per-instruction samples (profile with --section SourceCounters)", file=sys.stderr)
        return 1
    r = regions(rows)
    S, E = r["samples"] or 1.0, r["executed"] or 1.0
    print(f"{len(rows)} instructions, {r['samples']:.0f} samples, {r['executed']:.4g} warp instructions executed")
    print(f"{'loop (instruction indices)':<28} {'size':>6} {'RCP':>4} {'samples':>8} {'executed':>9}  stalls")
    for a0, b0, n, rcp, s, e in sorted(r["loops"], key=lambda t: t[2]):
        if s / S >= a.min:
            print(f"{a0:>12}-{b0:<15} {n:>6} {rcp:>4} {s / S:>8.1%} {e / E:>9.1%}  {stalls(rows, a0, b0)}")
    print(f"barrier instructions: {r['barrier_samples'] / S:.1%} of the samples")
    print(f"whole kernel: {stalls(rows, 0, len(rows) - 1, 6)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
