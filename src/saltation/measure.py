"""Analysis of a run's series: steady state, block averages, hops, decay length.

SI §S2 (steady Q), SI §S4 (hops, SI Eqs 12-15), SI §S6 (l_nu, SI Eq. 17).
"""

from __future__ import annotations

import math

import numpy as np

G = 9.81


def steady_onset(t: np.ndarray, q: np.ndarray, *, tolerance: float = 0.1, window: float = 0.2,
                 min_onset: float = 0.25) -> float:
    """Time (s) after which the running mean of Q over `window` stays within
    max(tolerance |ref|, 3 sigma) of ref, the mean of the last half of the run
    (taken as steady); sigma is the spread of the running mean over that last
    half, so that small boxes with large fluctuations are judged fairly.
    Never earlier than min_onset (s) after the start: the injected grains'
    own momentum can make Q look steady before the bed has responded."""
    t, q = np.asarray(t), np.asarray(q)
    if len(t) < 4:
        return float(t[0]) if len(t) else math.nan
    half = len(q) // 2
    ref = np.mean(q[half:])
    dt = t[1] - t[0]
    w = max(1, min(int(round(window / dt)), half))
    run = np.convolve(q, np.ones(w) / w, mode="valid")  # run[i] averages q[i:i+w]
    spread = np.std(run[half:]) if len(run) > half + 1 else 0.0
    bad = np.abs(run - ref) > max(tolerance * abs(ref), 3 * spread)
    idx = np.nonzero(bad)[0]
    i0 = 0 if len(idx) == 0 else idx[-1] + 1
    i_min = int(np.searchsorted(t, t[0] + min_onset))
    return float(t[min(max(i0, i_min), half)])


def block_average(x: np.ndarray, n_blocks: int = 10) -> tuple[float, float]:
    """Mean and its standard error from n_blocks contiguous blocks (time series
    correlations shorter than a block are accounted for)."""
    x = np.asarray(x, float)
    if len(x) == 0:
        return math.nan, math.nan
    nb = min(n_blocks, len(x))
    blocks = np.array([b.mean() for b in np.array_split(x, nb)])
    err = blocks.std(ddof=1) / math.sqrt(nb) if nb > 1 else math.nan
    return float(x.mean()), float(err)


def hop_statistics(hops: np.ndarray) -> dict:
    """Mean lift-off and impact velocities of hops and the hop length (SI §S4).

    hops: (n, 7) = t_liftoff, u_up, v_up, u_down, v_down, dx, d (already
    filtered to lift-off v_z >= sqrt(6 g d) by the core)."""
    out = {"n_hops": int(len(hops))}
    if len(hops) == 0:
        return out | {k: math.nan for k in ("u_down", "u_up", "v_up", "u0", "l_hop", "l_hop_measured",
                                            "u_down_err", "u_up_err", "v_up_err")}
    u_up, v_up, u_dn = hops[:, 1], hops[:, 2], hops[:, 3]
    se = lambda a: float(a.std(ddof=1) / math.sqrt(len(a))) if len(a) > 1 else math.nan
    u_down_m, u_up_m, v_up_m = float(u_dn.mean()), float(u_up.mean()), float(v_up.mean())
    return out | {
        "u_down": u_down_m, "u_up": u_up_m, "v_up": v_up_m,
        "u_down_err": se(u_dn), "u_up_err": se(u_up), "v_up_err": se(v_up),
        "u0": 0.5 * (u_down_m + u_up_m),                     # SI Eq. 12
        "l_hop": (u_down_m - u_up_m) * v_up_m / G,            # SI Eq. 15
        "l_hop_measured": float(hops[:, 5].mean()),
    }


def decay_length(z: np.ndarray, conc: np.ndarray, z_min: float) -> float:
    """l_nu of nu(z) = nu0 exp(-z / l_nu) (SI Eq. 17): least squares of ln nu
    on the bins above z_min with nu > 0 (m)."""
    m = (z > z_min) & (conc > 0)
    if m.sum() < 3:
        return math.nan
    slope = np.polyfit(z[m], np.log(conc[m]), 1, w=np.sqrt(conc[m] / conc[m].max()))[0]
    return float(-1.0 / slope) if slope < 0 else math.nan
