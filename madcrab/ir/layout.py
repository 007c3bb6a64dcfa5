"""Where the IR is: the IP and the crab-cavity groups on its two sides.

A local crab-crossing scheme has crab cavities on both sides of the IP. Each side's
group is every CRABCAVITY between the IP and the neighbouring IP (a MARKER named ``ip*``)
or, without one, the ring's end on that side; the cavities that crab (a linear
horizontal kick) form the group, the others are listed with the reason they were left
out. Named cavities (``crab_before=[...]``) replace the search on their side.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import IRCheckError, MadxNameError
from ..lattice import Lattice
from ..optics.ring_maps import CRAB_KEYWORD

__all__ = ["CrabGroup", "IRLayout", "find_ip", "find_layout"]


@dataclass
class CrabGroup:
    """The crab cavities of one side of the IP, ordered from the IP outwards.

    Attributes
    ----------
    side : str
        ``"before"`` (upstream, the paper's CCB) or ``"after"`` (downstream, CCA).
    indices : list of int
        Element indices, nearest the IP first; the last one opens (before) or closes
        (after) the crab bump.
    names : list of str
    """

    side: str
    indices: list[int]
    names: list[str]

    @property
    def outer(self) -> int:
        """Index of the cavity farthest from the IP (where the bump starts or ends)."""
        return self.indices[-1]


@dataclass
class IRLayout:
    """The IP, the two crab-cavity groups and the points the maps are taken at.

    Points (element entrances, see :mod:`madcrab.optics.ring_maps`): ``p_ip`` the exit
    of the IP element, ``p_b`` the entrance of the outer cavity before the IP, ``p_a``
    the exit of the outer cavity after it. ``excluded``: ``(name, reason)`` of every
    crab cavity of the ring not in a group.
    """

    i_ip: int
    ip: str
    before: CrabGroup
    after: CrabGroup
    excluded: list[tuple[str, str]] = field(default_factory=list)

    @property
    def p_ip(self) -> int:
        return self.i_ip + 1

    @property
    def p_b(self) -> int:
        return self.before.outer

    @property
    def p_a(self) -> int:
        return self.after.outer + 1


def find_ip(lattice: Lattice, ip: str | None = None) -> int:
    """Index of the IP element.

    Default: the MARKER whose name starts with ``ip``, or else the only BEAMBEAM element
    (a marker and a BEAMBEAM element at the same ``s`` count as one IP).

    Raises
    ------
    MadxNameError
        ``ip`` given but not in the lattice.
    IRCheckError
        No candidate, or two or more (listed).
    """
    elements = lattice.elements
    if ip is not None:
        try:
            return lattice.index(ip)
        except KeyError:
            raise MadxNameError(f"IP element {ip!r} not found in sequence "
                                f"{lattice.name!r}") from None
    cands = _ip_candidates(lattice)
    s = lattice.s
    if not cands:
        raise IRCheckError(
            f"no IP found in sequence {lattice.name!r}: looked for a MARKER named ip* or a "
            f"BEAMBEAM element; name the IP with ip=... (madcrab check --ip NAME)")
    if len(cands) > 1:
        listed = ", ".join(f"{elements[i].name} ({elements[i].keyword}, s = {s[i]:.6g} m)"
                           for i in cands)
        raise IRCheckError(f"{len(cands)} candidate IPs in sequence {lattice.name!r}: {listed};"
                           f" choose one with ip=... (madcrab check --ip NAME)")
    return cands[0]


def _ip_candidates(lattice: Lattice) -> list[int]:
    elements = lattice.elements
    s = lattice.s
    markers = [i for i, e in enumerate(elements)
               if e.keyword == "marker" and e.name.lower().startswith("ip")]
    cands = list(markers)
    for i, e in enumerate(elements):
        if e.keyword == "beambeam" and not any(abs(s[i] - s[j]) < 1e-9 for j in markers):
            cands.append(i)
    return cands


def _by_name(lattice: Lattice, name: str, side: str) -> int:
    try:
        i = lattice.index(name)
    except KeyError:
        raise MadxNameError(f"crab cavity {name!r} ({side} the IP) not found in "
                            f"sequence {lattice.name!r}") from None
    e = lattice.elements[i]
    if e.keyword != CRAB_KEYWORD:
        raise IRCheckError(f"{name!r} is a {e.keyword.upper()}, not a CRABCAVITY")
    return i


def _side(lattice: Lattice, i_ip: int, step: int, stops: set[int]) -> list[int]:
    """Crab cavities from the IP going ``step`` (-1 upstream, +1 downstream) up to the
    next IP in ``stops`` or the ring's end, nearest first."""
    n = len(lattice.elements)
    out = []
    i = i_ip + step
    while 0 <= i < n and i not in stops:
        if lattice.elements[i].keyword == CRAB_KEYWORD:
            out.append(i)
        i += step
    return out


def find_layout(lattice: Lattice, i_ip: int, crab_before: Sequence[str] | None = None,
                crab_after: Sequence[str] | None = None,
                is_crabbing=lambda i: True) -> IRLayout:
    """The crab-cavity groups around the IP ``i_ip``.

    Parameters
    ----------
    crab_before, crab_after : lists of names, optional
        The cavities of a side (replace the search on that side).
    is_crabbing : callable(index) -> str or True
        True when the cavity gives a linear horizontal crab kick, else the reason it
        does not (``"VOLT = 0"``...): such cavities are left out of a searched group.

    With one IP and no cavity between it and one end of the ring, that side wraps
    around the ring (the cavities nearer the IP that way round).
    """
    elements = lattice.elements
    n = len(elements)
    stops = set(_ip_candidates(lattice)) - {i_ip}
    before = _side(lattice, i_ip, -1, stops)
    after = _side(lattice, i_ip, +1, stops)
    if not stops and (not before or not after):
        # a ring with one IP at (or near) its start or end: split the crab cavities by
        # the shorter way round from the IP
        # by path length, or by position where the lattice has no length
        s = np.asarray(lattice.s, dtype=float)
        length = float(s[-1])
        if not length > 0:
            s, length = np.arange(n, dtype=float), float(n)
        allc = [i for i, e in enumerate(elements) if e.keyword == CRAB_KEYWORD]
        up = {i: (s[i_ip] - s[i]) % length for i in allc}
        before = sorted((i for i in allc if up[i] <= length - up[i] and i != i_ip),
                        key=lambda i: up[i])
        after = sorted((i for i in allc if i not in before), key=lambda i: -up[i])
    excluded: list[tuple[str, str]] = []

    def group(side: str, found: list[int], named: Sequence[str] | None) -> CrabGroup:
        if named:
            idx = [_by_name(lattice, nm, side) for nm in named]
            dist = {i: ((i_ip - i) if side == "before" else (i - i_ip)) % n for i in idx}
            idx.sort(key=lambda i: dist[i])
            for i in found:
                if i not in idx:
                    excluded.append((elements[i].name, f"not among the named {side} cavities"))
        else:
            idx = []
            for i in found:
                why = is_crabbing(i)
                if why is True:
                    idx.append(i)
                else:
                    excluded.append((elements[i].name, f"{side} the IP, but {why}"))
        return CrabGroup(side, idx, [elements[i].name for i in idx])

    gb = group("before", before, crab_before)
    ga = group("after", after, crab_after)
    used = set(gb.indices) | set(ga.indices) | {i for i in before + after}
    for i, e in enumerate(elements):
        if e.keyword == CRAB_KEYWORD and i not in used:
            excluded.append((e.name, "beyond the neighbouring IP (belongs to another IR)"))
    ipname = elements[i_ip].name
    if set(gb.indices) & set(ga.indices):
        both = sorted(set(gb.indices) & set(ga.indices))
        raise IRCheckError(f"crab cavit{'ies' if len(both) > 1 else 'y'} "
                           f"{', '.join(elements[i].name for i in both)} named on both sides "
                           f"of the IP {ipname!r}")
    if not gb.indices or not ga.indices:
        found = gb.names + ga.names
        if len(found) == 1:
            raise IRCheckError(
                f"only one CRABCAVITY ({found[0]!r}) found around the IP {ipname!r}: a local "
                f"scheme needs one before and one after it (crab_before=..., crab_after=...)")
        off = [nm for nm, why in excluded if "the IP, but" in why]
        if off:
            many = len(off) > 1
            raise IRCheckError(
                f"crab cavit{'ies' if many else 'y'} {', '.join(off)} "
                f"{'are' if many else 'is'} off (no linear horizontal kick: VOLT = 0, a "
                f"LAG at the zero crossing of the cosine, or a TILT that crabs vertically; "
                f"madcrab checks horizontal crabbing): set VOLT/LAG so that they crab the "
                f"beam, or name the right ones with crab_before=/crab_after= "
                f"(--crab-before/--crab-after)")
        side = "before" if not gb.indices else "after"
        off = "; ".join(f"{nm}: {why}" for nm, why in excluded)
        raise IRCheckError(
            f"no crabbing CRABCAVITY {side} the IP {ipname!r} in sequence {lattice.name!r}"
            f"{' (' + off + ')' if off else ''}; a local crab-crossing IR needs one on each "
            f"side: set VOLT/LAG so that they crab the beam (a linear horizontal kick), or "
            f"name them with crab_before=/crab_after= (--crab-before/--crab-after)")
    return IRLayout(i_ip, ipname, gb, ga, excluded)
