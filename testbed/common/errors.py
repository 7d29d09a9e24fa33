"""Error types for bad input: each names the file and line where known, and what was expected."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path


class InputError(ValueError):
    """Bad input. ``str()`` gives ``file:line: reason``; the parts are attributes."""

    def __init__(self, message: str, source: str | Path | None = None, line: int | None = None):
        self.source = None if source is None else str(source)
        self.line = line
        self.reason = message
        where = ""
        if self.source is not None:
            where = self.source + (f":{line}" if line is not None else "") + ": "
        elif line is not None:
            where = f"line {line}: "
        super().__init__(where + message)

    def __reduce__(self):  # noqa: ANN204
        # pickled with its parts (an error raised in another process: a campaign resolved
        # in a forked one), not only its text, which would come back as the reason
        return type(self), (self.reason, self.source, self.line)


class GeometryError(InputError):
    """A geometry file or geometry object that cannot be used."""


class DamageError(InputError):
    """A damage description that does not fit the lattice."""


class InputWarning(UserWarning):
    """Input that is accepted but probably not what was meant (the CLI prints it as
    ``warning: …``); ``str()`` names the file and line like :class:`InputError`."""

    def __init__(self, message: str, source: str | Path | None = None, line: int | None = None):
        where = ""
        if source is not None:
            where = str(source) + (f":{line}" if line is not None else "") + ": "
        super().__init__(where + message)


def reissue_warnings(caught: list[warnings.WarningMessage],
                     remake: Callable[[InputWarning], InputWarning | None]) -> None:  # fmt: skip
    """Issue again the warnings ``caught`` (``warnings.catch_warnings(record=True)``): each
    InputWarning as ``remake`` gives it (named by another file or line, say; None: not
    again), any other as it came."""
    for w in caught:
        if isinstance(w.message, InputWarning):
            again = remake(w.message)
            if again is not None:
                warnings.warn(again, stacklevel=3)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
