"""Build the compiled core's System from a scenario; time-step rules (DESIGN §2.2)."""

from __future__ import annotations

import math

import numpy as np

from . import _core
from .scenario import Scenario

#: Default dt as a fraction of the contact time of the lightest pair. Measured
#: (docs/timestep.md): at t_c/30 binary restitution is within 1 % of nominal
#: for e >= 0.8, head-on and oblique, grain-grain and grain-wall.
DEFAULT_DT_FRACTION = 30
#: A configured dt above t_c / MAX_DT_FRACTION is refused.
MAX_DT_FRACTION = 10

GRAVITY = 9.81  # m/s^2


def zeta_from_restitution(e: float) -> float:
    """Damping ratio of a linear spring-dashpot giving restitution e (DESIGN §2.2)."""
    ln = math.log(e)
    return -ln / math.sqrt(math.pi**2 + ln**2)


def contact_time(kn: float, meff: float, gamma_n: float) -> float:
    """t_c = pi / sqrt(kn/m_eff - (gamma_n/2)^2) (s), gamma_n in 1/s (DESIGN §2.2)."""
    w2 = kn / meff - 0.25 * gamma_n**2
    if w2 <= 0:
        return math.inf
    return math.pi / math.sqrt(w2)


def lightest_pair_contact_time(scn: Scenario) -> float:
    """Contact time of two of the smallest grains of the scenario (s)."""
    d = scn.grains.d_smallest
    m = scn.grains.density * math.pi * d**3 / 6
    meff = 0.5 * m
    c = scn.contact
    if c.damping == "restitution":
        gamma_n = 2 * zeta_from_restitution(c.restitution) * math.sqrt(c.kn / meff)
    else:
        gamma_n = c.gamma_n
    return contact_time(c.kn, meff, gamma_n)


class TimeStepError(ValueError):
    pass


def choose_dt(scn: Scenario) -> float:
    """The scenario's dt, or t_c/30; refuses dt > t_c/10 with a message naming run.dt."""
    tc = lightest_pair_contact_time(scn)
    if scn.run.dt is None:
        return tc / DEFAULT_DT_FRACTION
    if scn.run.dt > tc / MAX_DT_FRACTION:
        raise TimeStepError(
            f"run.dt: {scn.run.dt:.3g} s is above t_c/{MAX_DT_FRACTION} = "
            f"{tc / MAX_DT_FRACTION:.3g} s (t_c = {tc:.3g} s for the lightest pair); "
            f"allowed: 0 < dt <= {tc / MAX_DT_FRACTION:.3g} s"
        )
    return scn.run.dt


def system_params(scn: Scenario, *, wind: bool = False, dt: float | None = None) -> _core.SystemParams:
    """Core parameters for a scenario (wind coupling off unless ``wind``)."""
    p = _core.SystemParams()
    p.lx, p.ly, p.lz = scn.lengths()
    p.floor = True
    p.top_wall = True
    p.gravity = GRAVITY
    p.dt = choose_dt(scn) if dt is None else dt
    p.skin = scn.run.skin_dm * scn.d_m
    p.skin_min = scn.run.skin_min_dm * scn.d_m
    c = p.contact
    c.kn, c.kt, c.mu = scn.contact.kn, scn.contact.kt, scn.contact.mu
    c.use_restitution = scn.contact.damping == "restitution"
    c.restitution = scn.contact.restitution
    c.gamma_n, c.gamma_t = scn.contact.gamma_n, scn.contact.gamma_t
    w = p.wind
    sw = scn.wind
    w.enabled = wind
    w.feedback = sw.feedback
    w.ustar = sw.ustar
    w.rho_f, w.mu_f, w.kappa = sw.rho_f, sw.mu_f, sw.kappa
    w.z0 = sw.z0_dm * scn.d_m
    w.dz = sw.dz_dm * scn.d_m
    w.h0_bin = 0.5 * scn.d_m
    w.feedback_period = sw.feedback_period
    w.relaxation_time = sw.relaxation_time
    w.bed_height_period = sw.bed_height_period
    m = p.measure
    m.sample_period = scn.run.sample_period
    m.profile_period = scn.run.profile_period
    m.profile_dz = 0.5 * scn.d_m
    return p


def make_system(
    params: _core.SystemParams,
    positions: np.ndarray,
    radii: np.ndarray,
    density: float | np.ndarray,
    frozen: np.ndarray | None = None,
) -> _core.System:
    """A core System from arrays (positions (N,3) m, radii (N,) m)."""
    positions = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 3)
    radii = np.ascontiguousarray(radii, dtype=np.float64)
    dens = np.broadcast_to(np.asarray(density, dtype=np.float64), radii.shape).copy()
    frz = np.zeros(len(radii), np.uint8) if frozen is None else np.ascontiguousarray(frozen, np.uint8)
    return _core.System(params, positions, radii, dens, frz)
