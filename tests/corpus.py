"""The corpus recipe, once: how to load a lattice of ``tests/data/madx-corpus`` in madcrab
and in MAD-X (cpymad) the same way.

The recipe of ``manifest.csv`` (see the corpus README): in the lattice folder
``files/NAME`` (``workdir``), the ``pre_commands``, then ``CALL`` the main file and the
extra files in order, then the BEAM command (unless the files have it: ``(in file)``),
then the ``post_commands`` (HL-LHC: more CALLs), then ``USE`` the sequence. A line
(``twiss_mode == "line"``) needs the initial Twiss of ``line_init`` for TWISS.

API (import as ``from corpus import ...`` inside ``tests/``, or ``from tests.corpus import
...`` from the repository root)::

    NAMES                          # corpus lattice names, sorted
    r = recipe("xt_lhc_2024")      # a Recipe:
    r.text                         #   MAD-X text of the recipe (CALLs, BEAM, ..., USE)
    r.cwd                          #   folder the text must run in (CALLs are relative)
    r.sequence, r.is_line          #   sequence to USE; True for a transfer line
    r.twiss_init                   #   {} for a ring, line_init (betx, ...) for a line
    lat = load(r)                  # madcrab.loads(r.text, cwd=r.cwd), MadxWarnings
                                   #   silenced (keyword arguments go to madcrab.loads)
    with madx(r) as m:             # a cpymad Madx that has run r.text, in a temporary
        m.twiss(**r.twiss_init)    #   directory (MAD-X's output files land there, not
                                   #   in the repository); quit and removed on exit
    with madx_in(path) as m: ...   # the same for any folder (e.g. ``lattices/``), no text
    madx_expanded_elements(m, seq, indices)   # cpymad Elements of those nodes, and
    madx_elements(m, names)                   # {name: Element}, in fewer calls to MAD-X

``load`` and ``madx`` also accept a lattice name instead of a Recipe.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import tempfile
import warnings
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

CORPUS = Path(__file__).resolve().parent / "data" / "madx-corpus"
MANIFEST: dict[str, dict[str, str]] = {
    r["name"]: r for r in csv.DictReader(open(CORPUS / "manifest.csv", newline=""))}
NAMES: list[str] = sorted(MANIFEST)
#: The corpus lattices whose load + live MAD-X comparison takes more than a few seconds
#: (measured): their tests are marked ``slow`` by :func:`params`.
SLOW: frozenset[str] = frozenset({
    "xt_lhc_2024", "xt_hllhc15_crab", "xt_fccee_z_cw", "xt_lep", "xt_clic_dr", "xt_sls",
    "at_esrf_ebs", "xt_bessy3", "xt_sps_thick", "xt_psb_injection"})


def params(names=None) -> list:
    """``names`` (default all) as pytest parameters, the :data:`SLOW` ones marked slow."""
    return [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n
            for n in (NAMES if names is None else names)]


@dataclass(frozen=True)
class Recipe:
    """How one corpus lattice is read (see the module docstring)."""

    name: str
    cwd: Path
    text: str
    sequence: str
    is_line: bool
    twiss_init: dict[str, float] = field(default_factory=dict)
    #: folders (relative to ``cwd``) MAD-X's commands expect to exist (manifest ``mkdirs``)
    mkdirs: tuple[str, ...] = ()


def _split(cell: str | None) -> list[str]:
    return [f for f in (cell or "").split("|") if f.strip()]


def recipe(name: str) -> Recipe:
    """The manifest's recipe of corpus lattice ``name``."""
    r = MANIFEST[name]
    lines = []
    if r.get("pre_commands"):
        lines.append(r["pre_commands"])
    for f in [r["main_file"]] + _split(r.get("extra_calls")):
        lines.append(f'call, file="{f}";')
    if r["beam"].strip() and r["beam"].strip() != "(in file)":
        lines.append(r["beam"])
    if r.get("post_commands"):
        lines.append(r["post_commands"])
    lines.append(f"use, sequence={r['sequence']};")
    is_line = r.get("twiss_mode", "ring") == "line"
    init = json.loads(r["line_init"]) if is_line and r.get("line_init") else {}
    return Recipe(name=name, cwd=CORPUS / "files" / name / (r.get("workdir") or "."),
                  text="\n".join(lines) + "\n", sequence=r["sequence"], is_line=is_line,
                  twiss_init=init, mkdirs=tuple(_split(r.get("mkdirs"))))


def _as_recipe(r: Recipe | str) -> Recipe:
    return recipe(r) if isinstance(r, str) else r


def load(r: Recipe | str, **kwargs):
    """madcrab's lattice of the recipe (``madcrab.loads(r.text, cwd=r.cwd, **kwargs)``),
    with madcrab's MadxWarnings (skipped commands, unknown attributes) silenced."""
    import madcrab

    r = _as_recipe(r)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        return madcrab.loads(r.text, cwd=r.cwd, **kwargs)


def _link_tree(src: Path, dst: Path) -> None:
    """Real folders, symbolic links to the files: MAD-X reads the corpus files, and
    whatever it writes (also into sub-folders) stays in ``dst``."""
    for root, dirs, files in os.walk(src):
        rel = Path(root).relative_to(src)
        (dst / rel).mkdir(parents=True, exist_ok=True)
        for d in dirs:
            (dst / rel / d).mkdir(exist_ok=True)
        for f in files:
            os.symlink(Path(root) / f, dst / rel / f)


SUMMARY = ("q1", "q2", "dq1", "dq2")


def madx_twiss_of(text: str, columns: Sequence[str], summary: Sequence[str] = SUMMARY,
                  **twiss) -> tuple[dict[str, np.ndarray], dict[str, float]] | None:
    """MAD-X's ``TWISS`` (attributes ``twiss``) of the program ``text`` in a MAD-X
    session of its own: the ``columns`` as arrays and the ``summary`` values of its SUMM
    table, or None when its TWISS fails (no closed orbit, unstable)."""
    from cpymad.madx import Madx, TwissFailed

    m = Madx(stdout=False)
    try:
        m.input(text)
        try:
            t = m.twiss(**twiss)
        except TwissFailed:
            return None
        return ({c: np.asarray(t[c], dtype=float) for c in columns},
                {k: float(m.table.summ[k][0]) for k in summary})
    finally:
        m.quit()


def madx_expanded_elements(m, sequence: str, indices: Sequence[int]) -> list:
    """cpymad ``Element``s of the nodes ``indices`` of MAD-X's expanded ``sequence``, as
    ``m.sequence[sequence].expanded_elements[i]`` gives them, one call to MAD-X each.

    Each fetch is a round trip to the MAD-X process (~0.7 ms for the element's whole
    command): fetch only the nodes compared (``expanded_element_names()`` gives every
    name in one call). cpymad's ``__getitem__`` adds a call for the list's length."""
    from cpymad.madx import Element

    lib = m._libmadx
    out = []
    for i in indices:
        data = lib.get_expanded_element(sequence, i)
        data["index"] = i
        out.append(Element(m, data))
    return out


def madx_elements(m, names: Iterable[str]) -> dict:
    """``name -> m.elements[name]`` (cpymad ``Element``) for the ``names`` that MAD-X's
    global element list has, two calls to MAD-X each (``m.elements[name]`` makes four,
    ``name in m.elements`` two more)."""
    from cpymad.madx import Element

    lib = m._libmadx
    out = {}
    for name in names:
        index = lib.get_global_element_index(name.lower())
        if index >= 0:
            data = lib.get_global_element(index)
            data["index"] = index
            out[name] = Element(m, data)
    return out


@contextmanager
def madx_in(cwd: str | os.PathLike, text: str = "", mkdirs: tuple[str, ...] = (),
            **madx_kwargs) -> Iterator:
    """A cpymad ``Madx`` running in a temporary mirror of ``cwd`` (links to its files),
    after ``text``; quit and the folder removed on exit. ``madx_kwargs`` go to ``Madx``
    (default ``stdout=False``)."""
    from cpymad.madx import Madx

    tmp = Path(tempfile.mkdtemp(prefix="madcrab-madx-"))
    m = None
    try:
        _link_tree(Path(cwd), tmp)
        for d in mkdirs:
            (tmp / d).mkdir(parents=True, exist_ok=True)
        madx_kwargs.setdefault("stdout", False)
        m = Madx(cwd=str(tmp), **madx_kwargs)
        if text:
            m.input(text)
        yield m
    finally:
        if m is not None:
            try:
                m.quit()
            except Exception:  # noqa: BLE001 - a dead MAD-X process is already gone
                pass
        shutil.rmtree(tmp, ignore_errors=True)


@contextmanager
def madx(r: Recipe | str, **madx_kwargs) -> Iterator:
    """A cpymad ``Madx`` that has run the recipe (sequence USEd), in a temporary folder."""
    r = _as_recipe(r)
    with madx_in(r.cwd, r.text, r.mkdirs, **madx_kwargs) as m:
        yield m
