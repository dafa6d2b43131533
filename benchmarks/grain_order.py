"""Does the order of the grains in memory matter? The same bed, timed in several orders.

    python benchmarks/grain_order.py [--tiles 1] [--threads 1 2] [--steps 600]

The bed is bench_dem's small W1 bed (3 000 grains in 20 x 8 d_m, poured once
and cached in beds/); --tiles K lays K copies along x (K = 10: the paper-size
200 x 8 d_m bed of 30 000 grains) and relaxes the seams for 500 steps. Each
order is a permutation of that one state, so every order runs the same
physics: only which grains sit next to each other in the arrays changes.

Orders (cells of one largest diameter):
  layers   z layer, then y, then x: what the pour gives (bed.py fills lattice
           layers upward, and grains settle nearly straight down)
  z        by height alone
  columns  column by column (z within a column), the x columns taken in the
           folded order 0, nx-1, 1, nx-2, ... so that neighbours across the
           periodic seam are also near in memory
  slabs4   slabs 4 cells wide in the same folded order, layers within a slab

Prints seconds per particle-step (best of 4 repeats after 300 warm-up
steps) and the core's bytes per grain. Results: docs/benchmarks/README.md.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # no idle BLAS threads beside ours

import argparse
import time

import numpy as np

from bench_dem import BIG, SMALL, TILES
from saltation import _core
from saltation.bed import bed_for, column_order, folded
from saltation.engine import make_system, system_params
from states import system_from_state


def grain_order(name: str, pos: np.ndarray, lx: float, ly: float, cell: float) -> np.ndarray:
    """The permutation of the grains at pos (N, 3; m) for order `name`."""
    nx, ny = max(1, int(lx // cell)), max(1, int(ly // cell))
    ix = np.clip((pos[:, 0] * (nx / lx)).astype(int), 0, nx - 1)
    iy = np.clip((pos[:, 1] * (ny / ly)).astype(int), 0, ny - 1)
    iz = np.floor(pos[:, 2] / cell).astype(int)
    if name == "layers":
        return np.lexsort((ix, iy, iz))
    if name == "z":
        return np.argsort(pos[:, 2], kind="stable")
    if name == "columns":
        return column_order(pos, lx, ly, cell)
    if name == "slabs4":
        slabs = max(1, nx // 4)
        return np.lexsort((ix, iy, iz, folded(np.minimum(ix * slabs // nx, slabs - 1), slabs)))
    raise ValueError(f"order: unknown '{name}'; choose one of {', '.join(ORDERS)}")


ORDERS = ("layers", "z", "columns", "slabs4")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tiles", type=int, default=1, help=f"copies along x ({TILES}: the big bed)")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--steps", type=int, default=600)
    a = ap.parse_args()
    if a.tiles < 1:
        ap.error("--tiles must be at least 1")
    _core.set_num_threads(2)
    bed = bed_for(SMALL)
    n = len(bed.radii)
    pos, radii = bed.state["pos"].reshape(3, n).T, bed.radii
    lx, ly, _ = SMALL.lengths()
    params = system_params(SMALL)
    if a.tiles > 1:
        params = system_params(BIG)
        params.lx = lx * a.tiles
        pos = np.vstack([pos + [k * lx, 0.0, 0.0] for k in range(a.tiles)])
        radii = np.tile(radii, a.tiles)
        relax = make_system(params, pos, radii, SMALL.grains.density)
        relax.advance(500)  # the seams
        pos = relax.positions
    for threads in a.threads:
        _core.set_num_threads(threads)
        for name in ORDERS:
            o = grain_order(name, pos, params.lx, ly, 2.0 * radii.max())
            s = system_from_state(params, {"pos": pos[o], "radii": radii[o]}, SMALL.grains.density)
            s.advance(300)
            best = np.inf
            for _ in range(4):
                t = time.perf_counter()
                s.advance(a.steps)
                best = min(best, (time.perf_counter() - t) / a.steps / s.n)
            print(f"{s.n} grains, {threads} thread(s), {name:8s}: {best:.3g} s/particle-step, "
                  f"{s.memory_bytes / s.n:.0f} B/grain", flush=True)


if __name__ == "__main__":
    main()
