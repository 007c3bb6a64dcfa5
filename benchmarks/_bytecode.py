"""madcrab's modules read from their bytecode, as from an installed package.

``pip install`` compiles a package's modules when it installs them, and Python writes a
source checkout's bytecode at its first import, so a user's process reads bytecode. A
machine where ``PYTHONDONTWRITEBYTECODE`` is set never writes it for the checkout, and
every process would compile madcrab's modules from source inside the timed code (the
reader's modules: ~0.1 s of an LHC load on the benchmark machine), while the peers'
(cpymad, xtrack) come from their installed bytecode. The benchmarks compile madcrab's
modules once before they measure (``py_compile`` writes the bytecode whatever that
variable says), so that both sides start alike.
"""

from __future__ import annotations

import compileall
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def compile_package() -> None:
    """Write the bytecode of every module of ``madcrab/`` (up-to-date files are kept)."""
    compileall.compile_dir(str(ROOT / "madcrab"), quiet=1)
