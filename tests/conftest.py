"""Shared helpers for the physics tests."""

import math

import numpy as np
import pytest

from saltation import _core
from saltation.engine import make_system

RHO_P = 2650.0
D_M = 200e-6


def mass_of(d, rho=RHO_P):
    return rho * math.pi * d**3 / 6


def params(lx=20 * D_M, ly=20 * D_M, lz=20 * D_M, *, e=0.9, mu=0.3, gravity=0.0, floor=True,
           dt=None, kn=157.0, kt=52.0):
    p = _core.SystemParams()
    p.lx, p.ly, p.lz = lx, ly, lz
    p.gravity = gravity
    p.floor = floor
    p.contact.kn, p.contact.kt, p.contact.mu = kn, kt, mu
    p.contact.restitution = e
    p.skin = 0.2 * D_M
    p.grains_per_thread = 0  # every thread for these small systems: tests compare thread counts
    if dt is not None:
        p.dt = dt
    return p


def system(p, pos, diam, vel=None, frozen=None, omega=None):
    s = make_system(p, np.asarray(pos, float), np.asarray(diam, float) / 2, RHO_P, frozen)
    if vel is not None:
        s.set_velocities(np.asarray(vel, float))
    if omega is not None:
        s.set_angular_velocities(np.asarray(omega, float))
    return s


@pytest.fixture(autouse=True)
def _two_threads():
    _core.set_num_threads(2)
    yield
