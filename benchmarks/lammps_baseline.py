"""LAMMPS as an optional baseline of the engine benchmark: the same model, serial, on the CPU.

The model of warplane (paper eq. cov) written for LAMMPS: a 2D periodic box of side L at density 1,
two types (species s = +1 and -1, half each), WCA (``lj/cut`` at 2^(1/6) sigma, shifted), velocity
Verlet (``fix nve``) with dt = 0.001, and the friction + drive as ``fix addforce`` with atom-style
variables, f_x = -a_x (v_x - s V0), f_y = -a_y v_y; Verlet list with skin 0.4 checked every step
(``neigh_modify every 1 delay 0 check yes``), the same skin as warplane's. Start: a square lattice with
Gaussian velocities, a warm-up, then timed blocks, as ``bench_engine.warplane_run`` does.

LAMMPS evaluates the velocity-dependent force with the half-step velocity (first order in the
friction; warplane's trapezoidal friction is second order): the work per step is the same, which is
what the benchmark compares.

Install with ``pip install "lammps[mpi]"`` (the PyPI build, 22 Jul 2025); without it
:func:`available` is False and the benchmark prints a note instead of the column.

    python benchmarks/lammps_baseline.py --L 80 --steps 2000
"""

import argparse
import ctypes
import glob
import os
import sys
import time

import numpy as np

WCA_CUT = 2.0 ** (1.0 / 6.0)


def _preload_mpi():
    """The PyPI lammps wheel links libmpi.so.12 from the mpich wheel, installed under sys.prefix/lib,
    which the dynamic loader does not search: load it first, globally."""
    for lib in sorted(glob.glob(os.path.join(sys.prefix, "lib", "libmpi.so*"))):
        try:
            ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)
            return
        except OSError:
            continue


def _lammps():
    _preload_mpi()
    import lammps  # noqa: PLC0415 (optional dependency)

    return lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])


def available() -> tuple[bool, str]:
    """(True, version) if LAMMPS can be started here, else (False, why)."""
    try:
        lmp = _lammps()
    except Exception as exc:  # ImportError, OSError from the loader
        return False, f"LAMMPS not available ({type(exc).__name__}: {exc}); pip install \"lammps[mpi]\""
    try:
        return True, f"LAMMPS {lmp.version()}"
    finally:
        lmp.close()


class LammpsSystem:
    """The model in LAMMPS (serial), set up and warmed up; :meth:`run_block` times a block of steps
    (so that a caller can interleave it with warplane's blocks: the same machine state for both)."""

    def __init__(self, L, V0=4.0, ax=5.0, friction_ratio=0.5, seed=1, warmup=200):
        self.lmp = lmp = _lammps()
        ay = friction_ratio * ax
        n_side = int(L)
        cmds = f"""
units lj
dimension 2
boundary p p p
atom_style atomic
lattice sq 1.0
region box block 0 {n_side} 0 {n_side} -0.5 0.5
create_box 2 box
create_atoms 1 box
set type 1 type/ratio 2 0.5 {seed}
mass * 1.0
pair_style lj/cut {WCA_CUT!r}
pair_coeff * * 1.0 1.0 {WCA_CUT!r}
pair_modify shift yes
neighbor 0.4 bin
neigh_modify every 1 delay 0 check yes
velocity all create 1.0 {seed + 1} dist gaussian
group plus type 1
group minus type 2
variable fxp atom -{ax!r}*(vx-{V0!r})
variable fxm atom -{ax!r}*(vx+{V0!r})
variable fy atom -{ay!r}*vy
fix integrate all nve
fix drive_plus plus addforce v_fxp v_fy 0.0
fix drive_minus minus addforce v_fxm v_fy 0.0
fix plane all enforce2d
timestep 0.001
thermo 0
run {warmup}
"""
        try:
            for line in cmds.strip().splitlines():
                lmp.command(line)
            natoms = lmp.get_natoms()
            if natoms != n_side * n_side:
                raise RuntimeError(f"LAMMPS made {natoms} atoms, expected {n_side * n_side}")
        except BaseException:
            lmp.close()
            raise

    def run_block(self, steps: int) -> float:
        """Wall seconds per step of ``steps`` steps."""
        t = time.perf_counter()
        self.lmp.command(f"run {int(steps)} pre no post no")
        return (time.perf_counter() - t) / steps

    def close(self) -> None:
        self.lmp.close()


def lammps_run(L, steps, repeats=5, V0=4.0, ax=5.0, friction_ratio=0.5, seed=1, warmup=200):
    """Best and median wall seconds per step of LAMMPS (serial) over ``repeats`` timed blocks."""
    system = LammpsSystem(L, V0, ax, friction_ratio, seed, warmup)
    try:
        block = max(1, steps // max(1, repeats))
        walls = [system.run_block(block) for _ in range(max(1, repeats))]
        return min(walls), float(np.median(walls))
    finally:
        system.close()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--L", type=int, default=80)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    ok, why = available()
    if not ok:
        print(why)
        return
    best, med = lammps_run(args.L, args.steps, args.repeats)
    print(f"{why}, N = {args.L ** 2}: best block {best * 1e6:.1f} us/step, median {med * 1e6:.1f} us/step")


if __name__ == "__main__":
    main()
