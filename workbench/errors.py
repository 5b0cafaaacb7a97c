"""Typed errors of the workbench.

Two families matter to users:

* :class:`InputError` -- a parameter is unknown or out of its allowed range.
  Raised before any mesh is built or any solve starts; the CLI exits 2 and the
  service answers HTTP 422.
* :class:`NumericalError` -- a solve failed (Newton divergence, NaN, a
  degenerate mesh map).  It carries the simulated time, the step, the residual
  history and, once the scene has caught it, the partial result computed up
  to the failure (``error.result``).  The CLI exits 3.
"""

from __future__ import annotations

from typing import Any


def short_repr(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to about ``limit`` characters, for messages quoting a bad value.

    Never fails: an integer too long to print is described by its number of digits.
    """
    try:
        text = repr(value)
    except ValueError:  # an int beyond Python's digit limit for str()
        return f"<an integer of about {int(value.bit_length() * 0.30103) + 1} digits>"
    if len(text) > limit:
        text = text[:limit] + f"... ({len(text)} characters)"
    return text


class WorkbenchError(Exception):
    """Base class of all errors raised by the workbench."""


class InputError(WorkbenchError, ValueError):
    """A parameter value that is not allowed.

    Parameters
    ----------
    param:
        Name of the parameter.
    value:
        The rejected value (as given).
    allowed:
        Human-readable description of what is allowed.
    """

    def __init__(self, param: str, value: Any, allowed: str):
        self.param = param
        self.value = value
        self.allowed = allowed
        super().__init__(f"invalid value {short_repr(value)} for parameter '{param}': allowed "
                         f"is {allowed}")


class UnknownParameter(InputError):
    """A parameter name the scene does not have."""

    def __init__(self, param: str, value: Any, known: list[str]):
        allowed = "a known parameter name: " + ", ".join(known)
        super().__init__(param, value, allowed)
        Exception.__init__(self, f"unknown parameter {short_repr(param)} (given "
                                 f"{short_repr(value)}): allowed is "
                                 + allowed)


class Cancelled(WorkbenchError):
    """Raised from a progress callback to stop a running solve."""


class NumericalError(WorkbenchError):
    """A numerical failure during a solve.

    Attributes
    ----------
    reason:
        Short machine-readable kind (``"newton_divergence"``, ``"nan"``,
        ``"degenerate_mesh"``, ...).
    time, step:
        Simulated time and time-step index at which the failure happened
        (``step`` is 0 for steady solves).
    residuals:
        Newton residual norms of the failing solve, first to last.
    result:
        Partial :class:`workbench.result.Result` up to the failure, attached
        by the scene's ``run``; ``None`` until then.
    """

    reason = "numerical_failure"

    def __init__(self, message: str, *, time: float = 0.0, step: int = 0,
                 residuals: list[float] | None = None, **details: Any):
        self.message = message
        self.time = float(time)
        self.step = int(step)
        self.residuals = [float(r) for r in (residuals or [])]
        self.details = details
        self.result = None
        super().__init__(self.describe())

    def amend(self, text: str) -> None:
        """Append ``text`` to the message (and to the exception's printed form)."""
        self.message += text
        self.args = (self.describe(),)

    def describe(self) -> str:
        hist = ", ".join(f"{r:.3e}" for r in self.residuals[-8:])
        return (f"{self.reason}: {self.message} (t = {self.time:.6g} s, step {self.step}"
                + (f", residuals [{hist}]" if hist else "") + ")")

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description for the CLI and the service."""
        return {"reason": self.reason, "message": self.message, "time": self.time,
                "step": self.step, "residuals": self.residuals,
                **{k: v for k, v in self.details.items()}}


class NewtonDivergence(NumericalError):
    """Newton's method diverged: residual growth, NaN or iteration limit."""

    reason = "newton_divergence"


class DegenerateMesh(NumericalError):
    """The ALE mesh map folded: det(F) of the mesh deformation fell below a threshold."""

    reason = "degenerate_mesh"


class ContactRequired(NumericalError):
    """Two solid surfaces met (or passed through each other): the run needs contact.

    ``details`` name the pair of boundaries, the gap (m) and where it is.
    """

    reason = "contact_required"


class RemeshFailed(NumericalError):
    """Remeshing could not carry the state over (a transferred value is not finite)."""

    reason = "remesh_failed"
