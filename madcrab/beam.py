"""The reference particle and beam parameters of a MAD-X ``BEAM`` command.

Units follow MAD-X: energies and masses in GeV, lengths in m, ``brho`` in T m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

CLIGHT = 299_792_458.0  # m/s
QELECT = 1.602176634e-19  # C
EPSILON0 = 8.8541878128e-12  # F/m (CODATA 2018)
EMASS = 0.51099895000e-3  # GeV
PMASS = 0.93827208816  # GeV
NMASS = 0.93956542052  # GeV
MUMASS = 0.1056583755  # GeV

#: MAD-X particle names -> (mass [GeV], charge [e])
PARTICLES: dict[str, tuple[float, float]] = {
    "positron": (EMASS, 1.0),
    "electron": (EMASS, -1.0),
    "proton": (PMASS, 1.0),
    "antiproton": (PMASS, -1.0),
    "posmuon": (MUMASS, 1.0),
    "negmuon": (MUMASS, -1.0),
    "ion": (0.931494102, 1.0),
}


@dataclass
class Beam:
    """Reference particle and bunch parameters, as MAD-X's BEAM command defines them.

    Give exactly one of ``energy`` (total, GeV), ``pc`` (GeV), ``gamma``; MAD-X's default
    is ``energy = 1 GeV`` of a positron.

    Attributes
    ----------
    particle : str
    mass : float       rest energy [GeV]
    charge : float     [e]
    energy : float     total energy [GeV]
    pc : float         momentum times c [GeV]
    gamma, beta : float  relativistic factors of the reference particle
    brho : float       magnetic rigidity [T m]
    ex, ey : float     geometric emittances [m rad]
    et : float         longitudinal emittance (MAD-X: sigt*sige) [m]
    sigt : float       bunch length [m]
    sige : float       relative energy spread dE/E
    npart : float      particles per bunch
    kbunch : int       number of bunches
    """

    particle: str = "positron"
    mass: float = EMASS
    charge: float = 1.0
    energy: float = 1.0
    ex: float = 1.0
    ey: float = 1.0
    et: float = 1e-3
    sigt: float = 1.0
    sige: float = 1e-3
    npart: float = 0.0
    kbunch: int = 1
    bcurrent: float = 0.0
    radiate: bool = False
    sequence: str | None = None
    extra: dict = field(default_factory=dict)

    @classmethod
    def from_madx(cls, params: dict) -> Beam:
        """Build from evaluated BEAM attributes (lower-case MAD-X names)."""
        p = {k.lower(): v for k, v in params.items()}
        particle = str(p.get("particle", "positron")).lower()
        mass, charge = PARTICLES.get(particle, (None, None))
        if "mass" in p:
            mass = float(p["mass"])
        if "charge" in p:
            charge = float(p["charge"])
        if mass is None:
            mass, charge = PMASS if charge is None else mass, 1.0 if charge is None else charge
        if charge is None:
            charge = 1.0
        if "energy" in p:
            energy = float(p["energy"])
        elif "pc" in p:
            energy = math.hypot(float(p["pc"]), mass)
        elif "gamma" in p:
            energy = float(p["gamma"]) * mass
        elif "beta" in p:
            energy = mass / math.sqrt(1.0 - float(p["beta"]) ** 2)
        elif "brho" in p:
            pc = float(p["brho"]) * abs(charge) * CLIGHT * 1e-9
            energy = math.hypot(pc, mass)
        else:
            energy = 1.0
        kwargs = {k: p[k] for k in ("ex", "ey", "et", "sigt", "sige", "npart", "bcurrent")
                  if k in p}
        if "kbunch" in p:
            kwargs["kbunch"] = int(p["kbunch"])
        if "radiate" in p:
            kwargs["radiate"] = bool(p["radiate"])
        beam = cls(particle=particle, mass=mass, charge=charge, energy=energy,
                   sequence=p.get("sequence"), **kwargs)
        if "exn" in p and "ex" not in p:
            beam.ex = float(p["exn"]) / (beam.gamma * beam.beta)
        if "eyn" in p and "ey" not in p:
            beam.ey = float(p["eyn"]) / (beam.gamma * beam.beta)
        beam.extra = {k: v for k, v in p.items() if k not in beam.__dataclass_fields__}
        return beam

    @property
    def gamma(self) -> float:
        return self.energy / self.mass

    @property
    def pc(self) -> float:
        return math.sqrt(max(self.energy**2 - self.mass**2, 0.0))

    @property
    def beta(self) -> float:
        """Reference velocity over c (the ``beta0`` of the physics docs)."""
        return self.pc / self.energy

    @property
    def brho(self) -> float:
        """Magnetic rigidity [T m]."""
        return self.pc * 1e9 / (CLIGHT * abs(self.charge))

    @property
    def p0c_ev(self) -> float:
        """Reference momentum times c [eV]."""
        return self.pc * 1e9
