"""MAD-X's dictionary of commands and element classes, and its rule for their keywords.

MAD-X reads every command and element statement against the definition of its command
or class in its dictionary (``src/mad_dict.c``: one string per command and element
class, each attribute with its type; the data is :mod:`madcrab.madx.mad_dict`, generated
from MAD-X 5.09.03). ``scan_in_cmd`` (src/mad_cmdin.c) reads the keywords of the
statement in order; a word that is no attribute of the definition stops MAD-X
(``fatal_error("illegal keyword:", ...)``). An element statement is read against the
definition of its parent (``enter_element``, src/mad_elem.c: ``cmd->cmd_def =
parent->def``): a user class has its base class's attributes, so the base class decides.

``decode_par`` (src/mad_cmdpar.c) reads the value of a string attribute (``type``,
``from``, ``apertype``, ``particle``, ``sequence``, ...) and of an array written without
braces up to the next word that is an attribute of the definition: the words between
are part of the value, not keywords (``q: quadrupole, from=x, k2=1;`` is read, its
``from`` being ``x,k2=1``; ``q: quadrupole, type=t, k1=1, k2=1;`` stops at ``k2``).

Which statements (measured with MAD-X 5.09.03 through cpymad,
tests/test_madx_dictionary.py): element definitions (``q: quadrupole, ...``, ``q2: q,
...``, in a sequence too), re-statements (``q, k1=...;``), placements (``q, at=2,
...;``); every command but those MAD-X executes before reading its keywords (STOP,
QUIT, EXIT, HELP, SHOW, RETURN, VALUE, SYSTEM, TITLE, RESPLOT, EXEC). ``q->k2 = 3;`` of
an attribute outside the class is no statement of the element: MAD-X ignores it
(``q->k2`` stays 0).
"""

from __future__ import annotations

import difflib
import functools
import re
import sys
from collections.abc import Iterable, Iterator

from . import ast as A
from . import mad_dict

__all__ = ["COMMON_ATTRIBUTES", "MADX_VERSION", "TWISS_SILENT_ATTRIBUTES",
           "UNCHECKED_COMMANDS", "command_keywords", "element_keywords", "illegal_keywords",
           "kept_silently", "nearest", "parse_mad_dict"]

MADX_VERSION = mad_dict.MADX_VERSION

#: Commands MAD-X executes before it reads their keywords (``exec_command``,
#: src/mad_cmd.c): their words are never checked.
UNCHECKED_COMMANDS = frozenset({"stop", "quit", "exit", "help", "show", "return", "value",
                                "system", "title", "resplot", "exec"})



#: Attributes of MAD-X's element classes (of most, see :func:`element_keywords`) that
#: carry no physics for madcrab (aperture, bookkeeping, survey and slicing options, the
#: misalignment attributes an element statement carries): kept, never warned about.
COMMON_ATTRIBUTES: frozenset[str] = frozenset({
    "l", "at", "from", "apertype", "aperture", "aper_offset", "aper_tol", "aper_vx",
    "aper_vy", "slot_id", "assembly_id", "mech_sep", "v_pos", "magnet", "kmax", "kmin",
    "calib", "polarity", "type", "comments", "model", "method", "nst", "thick",
    "dx", "dy", "ds", "dphi", "dtheta", "dpsi", "add_angle", "lrad",
    "kill_ent_fringe", "kill_exi_fringe", "fringe", "slice", "exact", "aper_tilt",
})

_FRINGE_PTC = ("knl", "ksl", "e1", "e2", "f1", "f2", "h1", "h2", "fint", "fintx", "hgap",
               "frngmax")
_KICKER_FLAGS = ("chflag", "cvflag", "frngmax")
_DETECTOR = ("tilt",)

#: Attributes MAD-X 5.09 defines for a class (its ``mad_dict.c``) that do not change its
#: TWISS (PTC, MAKETHIN, tracking, aperture or noise options): madcrab keeps them and
#: does not warn. Measured with MAD-X 5.09.03 (cpymad): each set alone on the element in
#: a small ring leaves the tunes, chromaticities, beta, orbit and dispersion of TWISS
#: unchanged, chromaticity to 1e-9 (``tests/test_other_labs.py``). Not here because they
#: change MAD-X's TWISS and madcrab does not read them (so they are warned about): KICKER
#: ``chkick cvkick`` (the orbit correctors' settings), SOLENOID ``xtilt``; not measured:
#: RFCAVITY's and BEAMBEAM's others.
TWISS_SILENT_ATTRIBUTES: dict[str, frozenset[str]] = {k: frozenset(v) for k, v in {
    "drift": ("tilt", "rbend_length"),
    "sbend": ("fcsr", "knl", "ksl", "f1", "f2", "frngmax", "slice_straight"),
    "rbend": ("fcsr", "knl", "ksl", "f1", "f2", "frngmax", "true_rbend", "slice_straight"),
    "quadrupole": _FRINGE_PTC + ("k0",),
    "sextupole": _FRINGE_PTC,
    "octupole": _FRINGE_PTC,
    "multipole": ("noise", "noisemax", "npeak", "ntune", "nlag", "frngmax", "ksi",
                  "time_var"),
    "solenoid": ("knl", "ksl", "rot_start", "f1", "f2", "fint", "fintx", "hgap", "frngmax"),
    "hkicker": ("chflag", "frngmax"), "vkicker": ("cvflag", "frngmax"),
    "kicker": _KICKER_FLAGS, "tkicker": _KICKER_FLAGS,
    "crabcavity": ("betrf", "pg", "shunt", "tfill", "eloss", "volterr", "lagerr", "nbin",
                   "binmax", "lfile", "tfile"),
    "monitor": _DETECTOR, "hmonitor": _DETECTOR, "vmonitor": _DETECTOR,
    "instrument": _DETECTOR, "placeholder": _DETECTOR, "rcollimator": _DETECTOR,
    "ecollimator": _DETECTOR,
    "collimator": ("tilt", "xma", "yma", "current", "l_int", "closed_orbit"),
    "matrix": ("time_var",),
    "dipedge": ("he", "entrance"),
    "changeref": ("misexit",),
    "rfmultipole": ("noise", "noisemax", "npeak", "ntune", "nlag", "no_cavity_totalpath"),
    "wire": ("closed_orbit",),
}.items()}


def kept_silently(base: str, attr: str) -> bool:
    """True when madcrab keeps attribute ``attr`` of a MAD-X class ``base`` (an alias
    included, e.g. ``hkicker``) without a warning though no element family reads it
    (:data:`COMMON_ATTRIBUTES`, :data:`TWISS_SILENT_ATTRIBUTES`)."""
    return attr in COMMON_ATTRIBUTES or attr in TWISS_SILENT_ATTRIBUTES.get(base, ())


def _table(source: dict[str, str]) -> dict[str, dict[str, str]]:
    return {name: dict(item.split(":") for item in text.split())
            for name, text in source.items()}


#: the element classes' attributes once read (asked once per element statement)
_ELEMENTS: dict[str, dict[str, str]] = {}


@functools.cache
def _elements() -> dict[str, dict[str, str]]:
    _ELEMENTS.update(_table(mad_dict.ELEMENTS))
    return _ELEMENTS


@functools.cache
def _commands() -> dict[str, dict[str, str]]:
    return _table(mad_dict.COMMANDS)


def element_keywords(base: str) -> dict[str, str] | None:
    """The attributes of MAD-X element class ``base`` with their type codes (``"r"``
    real, ``"i"`` integer, ``"l"`` logical, ``"s"`` string; upper case: an array), or
    None when ``base`` is no MAD-X class."""
    return _ELEMENTS.get(base) if _ELEMENTS else _elements().get(base)


def command_keywords(name: str) -> dict[str, str] | None:
    """The attributes of MAD-X command ``name`` (as :func:`element_keywords`), or None
    when it has no definition or MAD-X does not read its keywords
    (:data:`UNCHECKED_COMMANDS`)."""
    if name in UNCHECKED_COMMANDS:
        return None
    return _commands().get(name)


def illegal_keywords(args: Iterable, keywords: dict[str, str]) -> Iterator:
    """The arguments of one statement that MAD-X refuses, in order: a named argument
    whose name is no attribute of the definition ("illegal keyword"), or a positional
    value. After a string value the arguments up to the next attribute of the
    definition are part of that value (``decode_par``); after an array written without
    braces (``knl = 0.1, 0.2``) the positional values are its items, and a named
    argument that is no attribute stops MAD-X too (it is read as an item: "illegal
    format").

    Parameters
    ----------
    args : iterable of :class:`~madcrab.madx.ast.Arg`
        The statement's arguments in source order (``name`` None: positional).
    keywords : dict
        The definition's attributes (:func:`element_keywords`, :func:`command_keywords`).
    """
    after = ""   # "s": inside a string value, "a": after a brace-less array
    for a in args:
        name = a.name
        if name is not None and name in keywords:
            kind = keywords[name]
            braced = type(a.value) is A.Array
            after = "s" if kind in "sS" and not braced else \
                "a" if kind in "IR" and not braced else ""
            continue
        if after == "s" or (after == "a" and name is None):
            continue
        yield a


def nearest(word: str, keywords: Iterable[str]) -> str | None:
    """The attribute of ``keywords`` nearest to ``word`` (difflib), or None."""
    got = difflib.get_close_matches(word, list(keywords), n=1, cutoff=0.5)
    return got[0] if got else None


# ---------------------------------------------------------------------- generation
_HEAD = re.compile(r"\s*([a-z_0-9]+)\s*:\s*([a-z_0-9]+)((?:\s+[a-z_]+)?)\s+(-?\d+)\s+(-?\d+)")
_PAR = re.compile(r"([a-z_0-9]+)\s*=\s*\[\s*([lirsc])\s*(?:,\s*(\{)?)?")


def parse_mad_dict(text: str) -> dict[str, tuple[str, dict[str, str]]]:
    """The definitions of a ``command_def`` or ``element_def`` string of mad_dict.c:
    name -> (module, {attribute: type code}), in the string's order."""
    out: dict[str, tuple[str, dict[str, str]]] = {}
    for stmt in text.split(";"):
        m = _HEAD.match(stmt)
        if m is None:
            continue
        body = stmt[m.end():]
        pars = {}
        for p in _PAR.finditer(body):
            code = p.group(2)
            pars[p.group(1)] = code.upper() if p.group(3) else code
        out[m.group(1)] = (m.group(2), pars)
    return out


def library_strings(data: bytes) -> tuple[str, str]:
    """``(element_def, command_def)`` of MAD-X's dictionary as compiled into a MAD-X
    library (e.g. cpymad's ``libmadx``): the NUL-terminated strings that begin with the
    first element (``drift``) and the first particle (``antiproton``) definitions."""

    def string_at(marker: bytes) -> str:
        at = data.index(marker)
        return data[at:data.index(b"\0", at)].decode("ascii")

    return (string_at(b"drift: element none 0 1 "),
            string_at(b"antiproton: data none 0 0 "))


def _generate(library: str, version: str) -> str:
    with open(library, "rb") as f:
        elements_text, commands_text = library_strings(f.read())
    elements = parse_mad_dict(elements_text)
    commands = {k: v for k, v in parse_mad_dict(commands_text).items() if v[0] != "data"}

    def table(name: str, defs: dict) -> list[str]:
        lines = [f"{name}: dict[str, str] = {{"]
        for key, (_, pars) in defs.items():
            items = " ".join(f"{p}:{t}" for p, t in pars.items())
            lines.append(f"    {key!r}: (")
            chunk = ""
            for word in items.split():
                if len(chunk) + len(word) > 76:
                    lines.append(f"        {chunk!r}")
                    chunk = ""
                chunk += word + " "
            lines.append(f"        {chunk.rstrip()!r}),")
        lines.append("}")
        return lines

    head = [
        f'"""MAD-X {version}\'s dictionary: its element classes and commands with their',
        "attributes (generated; do not edit).",
        "",
        "The ``element_def`` and ``command_def`` strings of MAD-X's ``src/mad_dict.c``, read",
        f"from the MAD-X {version} library of cpymad (``cpymad/libmadx*.so``) by",
        "``python -m madcrab.madx.dictionary LIBRARY VERSION``. Each definition:",
        "``attribute:type`` with type ``l`` logical, ``i`` integer, ``r`` real, ``s`` string,",
        "``c`` constraint, upper case for an array (a default in braces). The particles",
        "(``data`` definitions) are left out. Read by :mod:`madcrab.madx.dictionary`.",
        '"""',
        "",
        f"MADX_VERSION = {version!r}",
        "",
    ]
    body = (head + ["#: element class -> its attributes"] + table("ELEMENTS", elements)
            + ["", "#: command -> its attributes"] + table("COMMANDS", commands))
    return "\n".join(body) + "\n"


if __name__ == "__main__":  # pragma: no cover - regenerates mad_dict.py
    sys.stdout.write(_generate(sys.argv[1], sys.argv[2]))
