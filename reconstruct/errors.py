"""The project's exceptions.

A small hierarchy, so that callers can catch one base class. Errors about
the caller's data derive from :class:`ValueError` as well, so code written
against plain numpy-style validation keeps working.
"""

from __future__ import annotations

__all__ = ["ReconstructError", "InputError", "EmptySetError", "MeshError", "one_line"]


class ReconstructError(Exception):
    """Base class of every exception raised on purpose by ``reconstruct``.

    Parameters
    ----------
    message : str
        What went wrong, naming the file and the place.
    hint : str, optional
        The library parameter that would get past it (``"overwrite"``,
        ``"spacing"``, ``"repair"``, ``"max_memory"``), for a front end to
        phrase in its own terms (the command line names its flag).
    """

    def __init__(self, message: str = "", *, hint: str | None = None) -> None:
        super().__init__(message)
        self.hint = hint


class InputError(ReconstructError, ValueError):
    """The data handed to ``reconstruct`` is invalid (bad values, bad file)."""


class EmptySetError(InputError):
    """An operation that needs non-empty sets was given an empty one."""


class MeshError(ReconstructError):
    """Valid input gave no usable mesh (e.g. manifold3d rejected it).

    Parameters
    ----------
    message : str
        What went wrong.
    status : str, optional
        The name of the manifold3d status, when the error comes from there.
    hint : str, optional
        As for :class:`ReconstructError`.
    """

    def __init__(self, message: str, status: str | None = None, *, hint: str | None = None) -> None:
        super().__init__(message, hint=hint)
        self.status = status


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (its type's name if it has none).

    Parameters
    ----------
    exc : BaseException

    Returns
    -------
    message : str

    Examples
    --------
    >>> one_line(ValueError("no such file:   plan.dcm ")), one_line(KeyError())
    ('no such file: plan.dcm', 'KeyError')
    """
    return " ".join(str(exc).split()) or type(exc).__name__
