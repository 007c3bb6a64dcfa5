"""``to_xtrack``: a madcrab lattice as an ``xtrack.Line``, element by element.

Each madcrab element becomes the xtrack element whose model matches madcrab's (the
attribute mapping is xtrack's own MAD-X loader's, ``xtrack/mad_loader.py``, applied to
madcrab's evaluated attributes):

==============  ===================================================================
madcrab         xtrack
==============  ===================================================================
SBEND           ``Bend``; ``k1 = 0``: ``model="bend-kick-bend"`` (the exact sector bend,
                whose linearisation is MAD-X's SBEND map); ``k1 != 0``:
                ``model="mat-kick-mat"`` (the thick combined-function map of the
                expanded Hamiltonian, MAD-X's tmsect). Linear edges with ``e1 e2 fint
                fintx hgap`` (MAD-X's tmfrng), ``tilt`` -> ``rot_s_rad``.
RBEND           the same ``Bend``, as madcrab and MAD-X convert it: arc length,
                edges ``e1 + angle/2``, ``e2 + angle/2``.
QUADRUPOLE      ``Quadrupole`` (``k1 k1s``), SEXTUPOLE ``Sextupole``, OCTUPOLE
                ``Octupole``; thin ones (``l = 0``, no field in MAD-X) ``Marker``.
MULTIPOLE       ``Multipole`` (``knl ksl``, ``length = lrad``, ``hxl`` the reference bend:
                MAD-X's ``angle`` where given, ``knl[0]`` the field, else ``knl[0]``;
                EFCOMP's dipole errors ``dkn0``, ``dks0`` add to ``knl[0]``, ``ksl[0]``
                beside ``hxl``). Field errors on other families are in their strengths.
KICKER ...      ``Multipole`` with ``knl = [-hkick]``, ``ksl = [vkick]`` (thick: ``isthick``).
RFCAVITY        ``Cavity``: ``voltage = VOLT 1e6 / |q|`` [V], ``frequency`` [Hz] (madcrab's
                ``freq_mhz``: ``harmon`` resolved as MAD-X), ``phase = 2 pi LAG``.
RFMULTIPOLE     ``RFMultipole`` (thin): ``phase phase_n phase_s = 2 pi (LAG, PNL,
                PSL)``, voltage and frequency as RFCAVITY's.
CRABCAVITY      ``CrabCavity``: ``crab_voltage = VOLT 1e6 / |q|`` [V], ``frequency =
                FREQ 1e6`` [Hz], ``phase = 2 pi LAG``, ``tilt`` -> ``rot_s_rad``: with
                the reference particle below, the kick of paper Eq. 1 with
                ``k_c = 2 pi f/(beta0 c)``, ``lambda = k_c V/(p0 c)``, ``phi_c = -2 pi LAG``
                (docs/physics.md), as madcrab's.
SOLENOID        ``UniformSolenoid`` (``ks``); a thin one (``ksi``): ``FirstOrderTaylorMap``
                of its linear map on momentum, with a warning (xtrack has none).
NLLENS          ``NonLinearLens`` (``knll cnll``): the elliptic lens, whose linear part
                is madcrab's model (the thin quadrupole ``k1 = 2 knll / cnll^2``).
TWCAVITY        ``Drift``, madcrab's (and MAD-X TWISS's) model; CHANGEREF without a
                patch ``Marker`` (madcrab's identity; with a patch: refused).
DIPEDGE         ``DipoleEdge``.
SROTATION ...   ``Rotation`` (``rot_s_rad``, ``rot_x_rad``, ``rot_y_rad``);
                TRANSLATION ``Translation`` (``shift_s = ds``, as xtrack's MAD-X loader).
MATRIX, ...     ``FirstOrderTaylorMap`` of madcrab's own affine map in MAD-X's
                ``(x, px, y, py, t, pt)`` (ELSEPARATOR, XROTATION, YROTATION too).
drifts, markers, monitors, collimators, inactive BEAMBEAM: ``Drift`` / ``Marker``.
==============  ===================================================================

Not exported, as madcrab's model has no such terms: a bend's ``k3`` (with a warning;
MAD-X's TWISS, tmbend, ignores it too) and ``h1 h2`` (second order only in madcrab).
WIRE is refused: madcrab's model is a drift, MAD-X's TWISS kicks with the wire current.

Element names are madcrab's (repeated names get xtrack's ``name:n`` suffixes, as
``Line.from_madx_sequence``). The reference particle is the lattice's BEAM.
xtrack is optional (``pip install madcrab[xsuite]``).
"""

from __future__ import annotations

import math
import os
import tempfile
import warnings
from contextlib import contextmanager

import numpy as np

from ..elements import to_madx_map
from ..errors import MadcrabError, MadcrabWarning
from ..lattice import Lattice

#: xtrack's model for a bend without gradient (exact) and with one (expanded, thick)
BEND_MODEL = "bend-kick-bend"
COMBINED_FUNCTION_MODEL = "mat-kick-mat"


def _import_xtrack():
    try:
        import xtrack as xt
    except ImportError as exc:
        raise MadcrabError(
            "to_xtrack needs xtrack (an optional dependency): pip install "
            f"'madcrab[xsuite]' ({exc})") from None
    return xt


def _f(value) -> float:
    return float(value or 0.0)


def _tilted(el, tilt: float):
    if tilt:
        el.rot_s_rad = tilt
    return el


def _affine(xt, e, beam):
    """A FirstOrderTaylorMap of madcrab's affine map in MAD-X's coordinates."""
    kick, r = e.madx_map(beam, 0.0)
    return xt.FirstOrderTaylorMap(length=e.length, m0=np.asarray(kick, dtype=float),
                                  m1=np.asarray(r, dtype=float))


def _bend(xt, e, edges: tuple[float, float]):
    if _f(e.k3) or _f(e.k3s):
        warnings.warn(f"to_xtrack: {e.name}: the bend's k3 = {_f(e.k3)}, k3s = {_f(e.k3s)} "
                      "are not exported (madcrab's bend model, as MAD-X's TWISS, has no "
                      "octupole component)", MadcrabWarning, stacklevel=4)
    k1 = _f(e.k1)
    fint = _f(e.fint)
    fintx = _f(e.fintx)
    kw = dict(length=e.length, angle=_f(e.angle), k1=k1,
              edge_entry_angle=edges[0], edge_exit_angle=edges[1],
              edge_entry_fint=fint, edge_exit_fint=fintx if fintx >= 0 else fint,
              edge_entry_hgap=_f(e.hgap), edge_exit_hgap=_f(e.hgap),
              model=BEND_MODEL if k1 == 0.0 else COMBINED_FUNCTION_MODEL)
    if _f(e.k2):
        kw["k2"] = _f(e.k2)
    if _f(e.k0) or _f(e.ktap):
        kw["k0"] = e._geometry()[2]   # the body's field: k0 (or h) + ktap h (MAD-X)
    return _tilted(xt.Bend(**kw), _f(e.tilt))


def _rf_multipole(xt, e, beam, charge: float):
    """An RFMULTIPOLE as ``xt.RFMultipole`` (xtrack's MAD-X loader does not convert it):
    ``voltage = VOLT 1e6 / |q|`` [V], ``frequency`` [Hz], ``phase = 2 pi LAG``,
    ``phase_n = 2 pi PNL``, ``phase_s = 2 pi PSL`` [rad], ``knl ksl`` as given, ``tilt``
    -> ``rot_s_rad``;
    xtrack's kick is madcrab's (``Delta px - i Delta py = -sum (knl cos(2 pi pnl - k z)
    + i ksl cos(2 pi psl - k z)) (x + iy)^n / n!``, the energy kick its potential's
    ``z`` derivative plus ``V sin(2 pi LAG - k z)``, ``k = 2 pi f / (beta0 c)``)."""
    if e.length:
        raise MadcrabError(f"to_xtrack: {e.name}: a thick RFMULTIPOLE (l = {e.length}) "
                           "has no xtrack counterpart")
    lists = [[float(v) for v in (getattr(e, a) or [0.0])] for a in ("knl", "ksl", "pnl",
                                                                    "psl")]
    n = max(len(v) for v in lists)
    knl, ksl, pnl, psl = (v + [0.0] * (n - len(v)) for v in lists)
    two_pi = 2.0 * math.pi
    el = xt.RFMultipole(voltage=_f(e.volt) * 1e6 / charge, frequency=e.freq_mhz(beam) * 1e6,
                        phase=two_pi * _f(e.lag), knl=knl, ksl=ksl,
                        phase_n=[two_pi * v for v in pnl], phase_s=[two_pi * v for v in psl],
                        order=n - 1)
    return _tilted(el, _f(e.tilt))


def _element(xt, e, beam):
    """The xtrack element of madcrab element ``e``."""
    kw = e.keyword
    length = e.length
    charge = abs(beam.charge) or 1.0
    if kw in ("drift", "marker", "monitor", "collimator", "beambeam"):
        return xt.Drift(length=length) if length else xt.Marker()
    if kw == "sbend":
        return _bend(xt, e, (_f(e.e1), _f(e.e2)))
    if kw == "rbend":
        return _bend(xt, e, e._edge_angles())
    tap = 1.0 + _f(getattr(e, "ktap", 0.0))   # MAD-X's KTAP of magnets
    if kw == "quadrupole":
        if not length:
            return xt.Marker()
        return _tilted(xt.Quadrupole(length=length, k1=_f(e.k1) * tap, k1s=_f(e.k1s) * tap),
                       _f(e.tilt))
    if kw == "sextupole":
        if not length:
            return xt.Marker()
        return _tilted(xt.Sextupole(length=length, k2=_f(e.k2) * tap, k2s=_f(e.k2s) * tap),
                       _f(e.tilt))
    if kw == "octupole":
        if not length:
            return xt.Marker()
        return _tilted(xt.Octupole(length=length, k3=_f(e.k3) * tap, k3s=_f(e.k3s) * tap),
                       _f(e.tilt))
    if kw == "multipole":
        knl = [float(v) * tap for v in (e.knl or [0.0])]
        ksl = [float(v) * tap for v in (e.ksl or [0.0])]
        n = max(len(knl), len(ksl))
        knl += [0.0] * (n - len(knl))
        ksl += [0.0] * (n - len(ksl))
        if ksl[0]:
            raise MadcrabError(f"to_xtrack: {e.name}: a MULTIPOLE with ksl[0] = {ksl[0]} "
                               "(vertical reference bend) has no xtrack counterpart")
        # the reference bend: ANGLE where given (knl[0] is then the field), else knl[0];
        # EFCOMP's dipole errors are fields beside it (kicks without momentum terms)
        hxl = _f(e.angle) or knl[0]
        knl[0] += _f(e.dkn0)
        ksl[0] += _f(e.dks0)
        el = xt.Multipole(knl=knl, ksl=ksl, order=n - 1, hxl=hxl, length=e._lrad())
        return _tilted(el, _f(e.tilt))
    if kw == "kicker":
        xk, yk = e.kicks()
        return xt.Multipole(knl=[-xk], ksl=[yk], length=length, isthick=bool(length))
    if kw == "rfcavity":
        return xt.Cavity(length=length, voltage=_f(e.volt) * 1e6 / charge,
                         frequency=e.freq_mhz(beam) * 1e6,
                         phase=2.0 * math.pi * _f(e.lag))
    if kw == "rfmultipole":
        return _rf_multipole(xt, e, beam, charge)
    if kw == "twcavity":
        # madcrab's (and MAD-X TWISS's) model: a drift (the element warns when VOLT != 0)
        return xt.Drift(length=length) if length else xt.Marker()
    if kw == "changeref":
        patch = [float(v) for v in list(e.patch_ang or []) + list(e.patch_trans or [])]
        if any(patch):
            raise MadcrabError(f"to_xtrack: {e.name}: CHANGEREF with patch_ang/patch_trans "
                               f"{patch} (madcrab's model is the identity, as MAD-X's "
                               "TWISS): no xtrack counterpart of that model")
        return xt.Marker()
    if kw == "nllens":
        return xt.NonLinearLens(knll=_f(e.knll), cnll=_f(e.cnll))
    if kw == "crabcavity":
        return _tilted(xt.CrabCavity(length=length, crab_voltage=_f(e.volt) * 1e6 / charge,
                                     frequency=e.freq_mhz(beam) * 1e6,
                                     phase=2.0 * math.pi * _f(e.lag)), _f(e.tilt))
    if kw == "solenoid":
        if not length and _f(e.ksi):
            # xtrack has no thin solenoid (its own MAD-X loader makes it a drift): its
            # linear map on momentum, with the same warning
            warnings.warn(f"to_xtrack: {e.name}: a thin SOLENOID (ksi = {_f(e.ksi)}) has "
                          "no xtrack element; exported as its linear map on momentum "
                          "(FirstOrderTaylorMap: no chromatic terms)", MadcrabWarning,
                          stacklevel=3)
            r = to_madx_map(e.linear_map(beam), beam.beta)
            return xt.FirstOrderTaylorMap(length=0.0, m0=np.zeros(6), m1=r)
        if not length or not _f(e.ks):
            return xt.Drift(length=length) if length else xt.Marker()
        return xt.UniformSolenoid(length=length, ks=_f(e.ks))
    if kw == "dipedge":
        return _tilted(xt.DipoleEdge(k=_f(e.h), e1=_f(e.e1), hgap=_f(e.hgap),
                                     fint=_f(e.fint)), _f(e.tilt))
    if kw == "srotation":
        return xt.Rotation(rot_s_rad=_f(e.angle))
    if kw == "translation":
        # ds as xtrack's own MAD-X loader passes it (convert_translation)
        return xt.Translation(shift_x=_f(e.dx), shift_y=_f(e.dy), shift_s=_f(e.ds))
    if kw in ("matrix", "elseparator", "xrotation", "yrotation"):
        return _affine(xt, e, beam)
    raise MadcrabError(f"to_xtrack: element {e.name!r} ({e.madx_keyword}) has no xtrack "
                       "counterpart in madcrab's exporter")


def to_xtrack(lattice: Lattice, tracker: bool = False):
    """The lattice as an :class:`xtrack.Line`, element by element (models in the
    module docstring), with the BEAM as reference particle.

    Parameters
    ----------
    lattice : Lattice
    tracker : bool
        Also build the tracker and compile its kernel (:func:`build_tracker`).

    Returns
    -------
    xtrack.Line
        ``particle_ref``: mass ``beam.mass`` [GeV] -> eV, charge ``beam.charge`` [e],
        ``p0c = beam.pc`` [GeV] -> eV.

    Raises
    ------
    MadcrabError
        xtrack is not installed, an element has no xtrack counterpart (names it), or
        the lattice is misaligned (MAD-X's frame changes have no xtrack counterpart
        here: export the aligned machine by setting ``lattice.align_errors = None``
        and removing the elements' ``dx ... dpsi``).
    """
    xt = _import_xtrack()
    index, _ = lattice.misalignments()
    if len(index):
        raise MadcrabError(
            f"to_xtrack: {len(index)} misaligned element(s) (EALIGN or dx ... dpsi), the "
            f"first {lattice.elements[int(index[0])].name!r} (element {int(index[0])}): "
            "their misalignments cannot be exported to xtrack; set "
            "lattice.align_errors = None (and remove their dx ... dpsi) to export the "
            "aligned machine")
    beam = lattice.beam
    elements = [_element(xt, e, beam) for e in lattice.elements]
    names = [e.name for e in lattice.elements]
    seen: dict[str, int] = {}
    unique = []
    for n in names:
        k = seen.get(n, 0)
        unique.append(n if k == 0 else f"{n}:{k}")
        seen[n] = k + 1
    line = xt.Line(elements=elements, element_names=unique)
    line.particle_ref = xt.Particles(mass0=beam.mass * 1e9, q0=beam.charge,
                                     p0c=beam.pc * 1e9)
    if tracker:
        build_tracker(line)
    return line


# ---------------------------------------------------------------- tracker
@contextmanager
def _outside_source_tree():
    """xobjects compiles with setuptools in the working directory, which fails inside a
    source tree with several top-level packages: compile in a temporary folder."""
    here = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="madcrab-xsuite-") as tmp:
        os.chdir(tmp)
        try:
            yield
        finally:
            os.chdir(here)


def build_tracker(line) -> None:
    """Build ``line``'s tracker and compile its tracking kernel (xtrack without prebuilt
    kernels: 1-5 min on a loaded 2-core machine), in a temporary folder.

    Parameters
    ----------
    line : xtrack.Line
    """
    _import_xtrack()
    import xobjects as xo

    xo.settings.allow_kernel_compilation = True
    os.environ.setdefault("XSUITE_ALLOW_KERNEL_COMPILATION", "1")
    with _outside_source_tree():
        line.build_tracker()
        # compile now (inside the temporary folder), not at the first track
        p = line.build_particles(x=0.0)
        line.track(p)
