"""The package face: ``dir(madcrab)`` and ``help(madcrab)`` list the public API,
lazy exports included (``to_xtrack``, ``read_tfs``, ``survey``)."""

from __future__ import annotations

import pydoc

import madcrab


def test_dir_and_help_list_the_public_api():
    names = dir(madcrab)
    for n in ("load", "twiss", "dispersion", "survey", "read_tfs", "write_tfs",
              "to_xtrack", "check_ir", "Lattice", "MadcrabError"):
        assert n in names, n
        assert n in madcrab.__all__, n
        assert getattr(madcrab, n) is not None
    text = pydoc.render_doc(madcrab, renderer=pydoc.plaintext)
    for n in ("to_xtrack", "read_tfs", "survey", "twiss"):
        assert n in text, n
