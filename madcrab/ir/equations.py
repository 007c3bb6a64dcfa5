"""The paper's equation numbers, one table: LaTeX label -> the number a reader holding the
paper sees (D. Xu, Y. Luo, Y. Hao, "Combined effects of crab dispersion and momentum
dispersion in colliders with local crab crossing scheme").

The numbers were counted from the paper's LaTeX source, in order: every ``equation``
environment is one number (an ``aligned`` or ``gathered`` block inside it shares it),
every row of an ``align`` without ``\\nonumber`` one number; the paper has 82, the
labelled ones are below (the unlabelled ones keep their place in the count, e.g. Eq. (53)
is the second after Eq. (51) stabilityCriterion). The same table is in ``docs/equations.md``.

Citations in madcrab read ``Eq. (63) CCstrength``: the number to look up, the label to
search the source for.
"""

from __future__ import annotations

import re

__all__ = ["EQUATION_NUMBERS", "cite", "number_citations"]

#: LaTeX label (without ``eq:``) -> equation number in the paper
EQUATION_NUMBERS: dict[str, int] = {
    "pxpz": 1,
    "transformation": 2,
    "definitionOfCrabDispersion": 3,
    "M-eta": 4,
    "J4": 5,
    "M-zeta": 6,
    "M-zeta-eta": 7,
    "lorentzBoost": 9,
    "headOnCollisionCondition": 10,
    "Rbar": 11,
    "r1-4c5-6": 12,
    "RwithoutCavities": 13,
    "RwithoutCavitiesSymplecticCondition": 14,
    "RbarWithoutCavities": 15,
    "RbarWithoutCavitiesSymplecticCondition": 16,
    "propagationAlongSection": 17,
    "Rcavities": 19,
    "RcavitiesSymplecticCondition": 20,
    "RbarCavities": 21,
    "RbarCavitiesSymplecticCondition": 22,
    "propagationAlongCavity": 23,
    "closedOrbitCondition": 25,
    "R44General": 26,
    "R44Diagonalized": 27,
    "R44GeneralDiagonalizedUV": 28,
    "gWRelation": 29,
    "relationTeng": 31,
    "closedOrbitDispersion": 32,
    "dispersionBeforeCollision": 39,
    "dispersionBeforeCollision1stOrder": 40,
    "dispersionBeforeCollisionFromDistribution": 42,
    "dispersionAfterCollision": 43,
    "dispersionAfterCollision1stOrder": 44,
    "ketaDef": 47,
    "Rt2": 48,
    "stabilityCriterion": 51,
    "constraintGivenByCrab": 56,
    "constraintGivenByMomentum": 57,
    "gaussianDistribution": 58,
    "zetabCrabDispersionLeakage": 60,
    "CCstrength": 63,
    "kzetaDef": 65,
    "closedOrbitDispersionFromCrabLeakage": 68,
    "zetaConstraintFromCrabLeakage": 69,
    "linearBB": 71,
    "linearBB2": 73,
    "dynamicalTuneAndBeta": 77,
    "zetaConstraintFromCrabLeakageBB": 80,
    "numericalCriterion": 82,
}

_CITATION = re.compile(r"\b(Eqs?\.) ((?:[A-Za-z][\w-]*(?:, | and | to )?)+)")


def cite(label: str) -> str:
    """``"Eq. (63) CCstrength"`` for ``"CCstrength"``; a label the paper does not have is
    returned as ``"Eq. label"`` (so that a typo shows)."""
    n = EQUATION_NUMBERS.get(label)
    return f"Eq. ({n}) {label}" if n is not None else f"Eq. {label}"


def _number(label: str) -> str:
    n = EQUATION_NUMBERS.get(label)
    return f"({n}) {label}" if n is not None else label


def number_citations(text: str) -> str:
    """Every ``Eq. label`` / ``Eqs. a, b and c`` of ``text`` with the paper's numbers
    inserted (``Eq. (63) CCstrength``); other text is left as it is."""

    def repl(m: re.Match) -> str:
        parts = re.split(r"(, | and | to )", m.group(2))
        return m.group(1) + " " + "".join(p if i % 2 else _number(p)
                                           for i, p in enumerate(parts))

    return _CITATION.sub(repl, text)
