"""Typed scenario models (DESIGN §2), TOML loading and presets.

Every physical quantity is in SI units unless the field name says otherwise:
``*_dm`` fields are in mean grain diameters d_m. Unknown keys are refused.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Literal, Optional

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

PRESETS_DIR = Path(__file__).parent / "presets"


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Grains(_Model):
    """Grain size distribution and material (DESIGN §2.1)."""

    distribution: Literal["uniform", "monodisperse", "lognormal"] = "uniform"
    d_min: float = Field(160e-6, gt=0, description="m; uniform lower bound")
    d_max: float = Field(240e-6, gt=0, description="m; uniform upper bound")
    d_median: float = Field(200e-6, gt=0, description="m; monodisperse size or lognormal median")
    sigma_log: float = Field(0.2, gt=0, le=1.0, description="lognormal: std of ln d")
    density: float = Field(2650.0, gt=0, description="kg/m^3")

    @model_validator(mode="after")
    def _bounds(self):
        if self.distribution == "uniform" and self.d_max < self.d_min:
            raise ValueError("grains.d_max must be >= grains.d_min")
        return self

    @property
    def d_mean(self) -> float:
        """Mean diameter d_m (m), the unit of every ``*_dm`` length."""
        if self.distribution == "uniform":
            return 0.5 * (self.d_min + self.d_max)
        if self.distribution == "monodisperse":
            return self.d_median
        return self.d_median * math.exp(0.5 * self.sigma_log**2)

    @property
    def d_largest(self) -> float:
        """Largest diameter the distribution can produce (m); lognormal is cut at +3 sigma."""
        if self.distribution == "uniform":
            return self.d_max
        if self.distribution == "monodisperse":
            return self.d_median
        return self.d_median * math.exp(3 * self.sigma_log)

    @property
    def d_smallest(self) -> float:
        if self.distribution == "uniform":
            return self.d_min
        if self.distribution == "monodisperse":
            return self.d_median
        return self.d_median * math.exp(-3 * self.sigma_log)

    def mean_volume(self) -> float:
        """Mean grain volume E[pi d^3 / 6] (m^3)."""
        if self.distribution == "uniform":
            a, b = self.d_min, self.d_max
            m3 = (b**4 - a**4) / (4 * (b - a)) if b > a else a**3
        elif self.distribution == "monodisperse":
            m3 = self.d_median**3
        else:
            m3 = self.d_median**3 * math.exp(4.5 * self.sigma_log**2)
        return math.pi / 6 * m3

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n diameters (m)."""
        if self.distribution == "uniform":
            return rng.uniform(self.d_min, self.d_max, n)
        if self.distribution == "monodisperse":
            return np.full(n, self.d_median)
        ln = rng.normal(math.log(self.d_median), self.sigma_log, n)
        lim = 3 * self.sigma_log
        return np.exp(np.clip(ln, math.log(self.d_median) - lim, math.log(self.d_median) + lim))


class Contact(_Model):
    """Contact law parameters (DESIGN §2.2, Table S1)."""

    kn: float = Field(157.0, gt=0, description="N/m")
    kt: float = Field(52.0, ge=0, description="N/m")
    mu: float = Field(0.3, ge=0, description="Coulomb friction coefficient")
    damping: Literal["restitution", "lammps"] = "restitution"
    restitution: float = Field(0.9, gt=0, le=1, description="normal restitution e")
    gamma_n: float = Field(0.0, ge=0, description="1/s, LAMMPS convention (damping='lammps')")
    gamma_t: float = Field(0.0, ge=0, description="1/s, LAMMPS convention (damping='lammps')")


class Box(_Model):
    """Domain size in mean diameters (DESIGN §2.3)."""

    lx_dm: float = Field(200.0, gt=0)
    ly_dm: float = Field(8.0, gt=0)
    lz_dm: float = Field(1000.0, gt=0)


class Ground(_Model):
    """Rigid ground under the mobile layer: the floor itself or a frozen monolayer."""

    kind: Literal["flat", "rough"] = "flat"


class Bed(_Model):
    """The mobile layer: give delta0_dm or n_grains (DESIGN §2.3)."""

    delta0_dm: Optional[float] = Field(None, ge=0, description="initial cover thickness (d_m)")
    n_grains: Optional[int] = Field(None, ge=0, description="number of mobile grains N_p")
    rest_energy: float = Field(
        1e-6, gt=0, description="at rest when mean kinetic energy per grain < rest_energy m g d_m"
    )
    max_settle_time: float = Field(2.0, gt=0, description="s; settling gives up after this")
    settle_damping: float = Field(
        20.0, ge=0, description="1/s; global viscous damping used only while settling"
    )

    @model_validator(mode="after")
    def _one_of(self):
        if (self.delta0_dm is None) == (self.n_grains is None):
            raise ValueError("bed: give exactly one of delta0_dm or n_grains")
        return self


class Wind(_Model):
    """Wind and its coupling to the grains (DESIGN §2.4)."""

    ustar: float = Field(0.4, ge=0, le=2.0, description="shear velocity u* (m/s)")
    feedback: bool = True
    feedback_period: int = Field(1, ge=1, description="steps between profile updates")
    relaxation_time: float = Field(
        1e-3, ge=0, description="s; time constant of tau_p following the grain drag (0: instantaneous)")
    rho_f: float = Field(1.225, gt=0, description="kg/m^3")
    mu_f: float = Field(1.8702e-5, gt=0, description="kg/(m s)")
    kappa: float = Field(0.4, gt=0)
    z0_dm: float = Field(1.0 / 30.0, gt=0, description="roughness length (d_m)")
    dz_dm: float = Field(0.5, gt=0, description="profile grid spacing (d_m)")
    bed_height_period: int = Field(1000, ge=1, description="steps between h0 evaluations")
    inject: int = Field(10, ge=0, description="grains injected to start transport")
    inject_speed: float = Field(1.0, ge=0, description="m/s, speed of injected grains")


class Run(_Model):
    """Run control."""

    duration: float = Field(10.0, gt=0, description="simulated time (s)")
    dt: Optional[float] = Field(None, gt=0, description="s; default t_c/30 of the lightest pair")
    output_interval: float = Field(0.01, gt=0, description="s between time-series points")
    skin_dm: float = Field(2.0, gt=0, description=(
        "largest Verlet skin (d_m), that of the fastest grains; 2 is within 2 % "
        "of the fastest on a saltating bed (docs/benchmarks/README.md)"))
    skin_min_dm: float = Field(0.005, gt=0, description=(
        "smallest Verlet skin (d_m): each list build gives each grain the skin "
        "800 |v| dt within [skin_min_dm, skin_dm]; equal values fix the skin; "
        "0.005 is the fastest on a bed at rest (docs/benchmarks/README.md)"))
    threads: Optional[int] = Field(None, ge=1, description=(
        "OpenMP threads for the core (default: OpenMP's); a system uses at most one per 512 "
        "grains, where more cost more than they give (docs/benchmarks/README.md, item 19); "
        "results do not depend on it"))
    sample_period: int = Field(10, ge=1, description="steps between scalar samples")
    profile_period: int = Field(100, ge=1, description="steps between profile samples")

    @model_validator(mode="after")
    def _skins(self):
        if self.skin_min_dm > self.skin_dm:
            raise ValueError("run.skin_min_dm must be <= run.skin_dm")
        return self


class Output(_Model):
    directory: str = "runs"
    snapshot_interval: Optional[float] = Field(None, gt=0, description="s between particle snapshots")
    bed_directory: str = "beds"


class Scenario(_Model):
    name: str = "scenario"
    seed: int = Field(0, ge=0)
    grains: Grains = Grains()
    contact: Contact = Contact()
    box: Box = Box()
    ground: Ground = Ground()
    bed: Bed = Bed(delta0_dm=15.0)
    wind: Wind = Wind()
    run: Run = Run()
    output: Output = Output()

    @property
    def d_m(self) -> float:
        return self.grains.d_mean

    def lengths(self) -> tuple[float, float, float]:
        """Box (Lx, Ly, Lz) in m."""
        d = self.d_m
        return self.box.lx_dm * d, self.box.ly_dm * d, self.box.lz_dm * d


class ScenarioError(ValueError):
    """A scenario that does not validate; the message names every bad field."""


def _format_validation(err: ValidationError) -> str:
    lines = []
    for e in err.errors():
        loc = ".".join(str(x) for x in e["loc"]) or "(scenario)"
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown key (not a field of this section)"
        lines.append(f"{loc}: {msg}")
    return "invalid scenario:\n  " + "\n  ".join(lines)


def scenario_from_dict(data: dict) -> Scenario:
    try:
        return Scenario.model_validate(data)
    except ValidationError as err:
        raise ScenarioError(_format_validation(err)) from None


def load_scenario(path: str | Path) -> Scenario:
    """Read a TOML scenario file, or a preset name (``quickstart``, ``kamath2022``)."""
    p = Path(path)
    if not p.exists() and (PRESETS_DIR / f"{path}.toml").exists():
        p = PRESETS_DIR / f"{path}.toml"
    try:
        data = tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise ScenarioError(f"scenario file not found: {path}") from None
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{path}: not valid TOML: {err}") from None
    return scenario_from_dict(data)
