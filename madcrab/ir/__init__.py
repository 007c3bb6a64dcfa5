"""The paper's IR wing: tolerance checks of a local crab-crossing interaction region.

* :mod:`.equations` -- the paper's equation numbers (label -> number), one table;
* :mod:`.formulas` -- the paper's closed-form results, one function per formula;
* :mod:`.criteria` -- the paper's tolerance criteria;
* :mod:`.layout` -- the IP and the crab-cavity groups on its two sides;
* :mod:`.report` -- :class:`IRReport`, text and JSON;
* :mod:`.check` -- :func:`check_ir`, the stages from the lattice to the report.
"""

from __future__ import annotations

from ..errors import IRCheckError
from .check import check_ir
from .report import IRReport, Quantity

__all__ = ["IRCheckError", "IRReport", "Quantity", "check_ir"]
