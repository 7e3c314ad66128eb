"""Faults injected into a procedure from outside the supervisor, as
:class:`~flexantenna.faults.FaultyBackend` injects them between the controller and the
robot: a contact estimate made wrong on its way to stage 3 (:func:`with_wrong_estimate`).

The supervisor and its stages know nothing of it: the procedure they run has each force
stage wrapped, and the wrapper changes the estimate in the run's context as the stage
begins.  Safety code is tested by injecting the fault it guards against.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from .context import Outcome, RunContext
from .measure import Measure
from .procedure import Procedure, Step
from .settings import SettingsError, StageName
from .stages import Stage

__all__ = ["EstimateFault", "with_wrong_estimate"]


@dataclass(frozen=True)
class EstimateFault:
    """A contact estimate made wrong: stage 3 is scheduled on ``scale * l_c + offset_m``.

    Parameters
    ----------
    scale : float
        The factor, > 0 (1: as estimated).
    offset_m : float
        Added after the factor (m).
    """

    scale: float = 1.0
    offset_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("scale", "offset_m"):
            v = getattr(self, name)
            if type(v) not in (int, float) or not math.isfinite(v):
                raise SettingsError(f"EstimateFault: {name}={v!r} must be a finite number")
        if not self.scale > 0:
            raise SettingsError(f"EstimateFault: scale={self.scale!r} must be > 0")

    def apply(self, contact_m: float) -> float:
        """The wrong contact point (m).

        Parameters
        ----------
        contact_m : float
            The estimate (m).
        """
        return self.scale * contact_m + self.offset_m


class _WrongEstimate:
    """A stage that begins on a wrong estimate: the inner stage, with the context's
    estimate changed by the fault as it enters."""

    def __init__(self, inner: Stage, fault: EstimateFault) -> None:
        self.inner, self.fault = inner, fault
        self.kind: StageName = inner.kind
        self.guarded = inner.guarded

    def enter(self, ctx: RunContext, m: Measure) -> Outcome | None:
        est = ctx.estimate
        if est is not None:
            ctx.estimate = dataclasses.replace(est, contact_m=self.fault.apply(est.contact_m))
        return self.inner.enter(ctx, m)

    def tick(self, ctx: RunContext, m: Measure, tau_s: float) -> Outcome | None:
        return self.inner.tick(ctx, m, tau_s)

    def exit(self, ctx: RunContext) -> None:
        self.inner.exit(ctx)


def with_wrong_estimate(procedure: Procedure, fault: EstimateFault) -> Procedure:
    """The procedure with every force stage scheduled on a wrong contact estimate.

    Parameters
    ----------
    procedure : Procedure
        The procedure (not changed).
    fault : EstimateFault
        How the estimate is wrong.
    """
    steps = [
        Step(_WrongEstimate(s.stage, fault), s.label, s.next) if s.stage.kind == "force" else s
        for s in procedure.steps
    ]
    return Procedure(steps, name=f"{procedure.name} (contact estimate wrong)")
