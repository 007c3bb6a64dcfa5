"""All of madcrab's exceptions and warnings, in one place.

``MadcrabError`` is the base of every error madcrab raises on purpose. Errors that come
from the input files are ``MadxError`` and carry the file, line and column where known.
"""

from __future__ import annotations


class MadcrabError(Exception):
    """Base of every madcrab error."""


class MadxError(MadcrabError):
    """An error in MAD-X input, with its position where known.

    Attributes
    ----------
    file : str or None
        File name as given (or ``"<string>"`` for :func:`madcrab.loads`).
    line, column : int or None
        1-based position of the offending text.
    """

    def __init__(self, message: str, file: str | None = None, line: int | None = None,
                 column: int | None = None, source_line: str | None = None):
        self.message = message
        self.file = file
        self.line = line
        self.column = column
        self.source_line = source_line
        super().__init__(self._format())

    def _format(self) -> str:
        where = ""
        if self.file is not None or self.line is not None:
            where = f"{self.file or '<string>'}"
            if self.line is not None:
                where += f":{self.line}"
                if self.column is not None:
                    where += f":{self.column}"
            where += ": "
        text = where + self.message
        if self.source_line is not None:
            text += "\n    " + self.source_line.rstrip("\n")
            if self.column is not None:
                # Tabs keep their width so the caret lines up.
                pad = "".join("\t" if c == "\t" else " "
                              for c in self.source_line[: self.column - 1])
                text += "\n    " + pad + "^"
        return text


class MadxSyntaxError(MadxError):
    """The text is not MAD-X: names file, line, column, the line and what was expected."""


class MadxNameError(MadxError):
    """An undefined variable, element, sequence or attribute was used where a value is needed."""


class MadxCycleError(MadxError):
    """Deferred expressions that depend on each other in a cycle."""


class MadxUnsupportedError(MadxError):
    """A MAD-X construct that madcrab refuses (named, with its position)."""


class MadxFileError(MadxError):
    """A ``CALL`` (or load) of a file that cannot be read."""


class MadxElementError(MadxError):
    """An unknown element class or attribute (raised with ``strict=True``)."""


class MadxKeywordError(MadxElementError):
    """A word MAD-X refuses as a keyword of a command or element class ("illegal
    keyword": MAD-X stops there); the message names the nearest attribute of the class.

    Attributes
    ----------
    keyword : str
        The word as written.
    owner : str
        The command or element class whose definition lacks it (``"quadrupole"``).
    suggestion : str or None
        The nearest attribute of ``owner`` (difflib), if any.
    """

    def __init__(self, message: str, file: str | None = None, line: int | None = None,
                 column: int | None = None, source_line: str | None = None,
                 keyword: str = "", owner: str = "", suggestion: str | None = None):
        self.keyword = keyword
        self.owner = owner
        self.suggestion = suggestion
        super().__init__(message, file, line, column, source_line)


class SequenceError(MadxError):
    """A sequence that cannot be expanded: overlap, negative drift, missing end."""


class UnstableLatticeError(MadcrabError):
    """No stable periodic solution; the message names the plane or mode and the numbers.

    Attributes
    ----------
    plane : str or None
        The (first) unstable plane or mode (``"x"``, ``"y"``, ``"z"``, ``"xy"``, ...).
    planes : tuple of str
        Every unstable plane among ``"x" "y" "z"`` (from ``plane`` unless given).
    value : object
        The numbers (``cos mu``, eigenvalues, residual).
    """

    def __init__(self, message: str, plane: str | None = None, value: object = None,
                 planes: tuple[str, ...] | None = None):
        self.plane = plane
        self.value = value
        if planes is None:
            named = plane is not None and set(plane) <= set("xyz-")
            planes = tuple(p for p in "xyz" if named and p in plane)
        self.planes = tuple(planes)
        super().__init__(message)


class LostParticleError(MadcrabError):
    """A particle left the physical or numerical aperture during tracking."""


class MadxWarning(UserWarning):
    """A warning about MAD-X input (skipped command, unknown attribute, ...)."""


class MadcrabWarning(UserWarning):
    """A warning about physics or numerics (non-symplectic matrix, 4-D twiss with crabs, ...)."""


class IRCheckError(MadcrabError):
    """The lattice is not a local crab-crossing IR madcrab can check: no IP, more than
    one candidate IP, no crab cavity on one side, crab cavities off. The message says
    what was looked for and what to pass instead."""
