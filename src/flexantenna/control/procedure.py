"""Procedures: ordered stages with their settings, and where each outcome leads.

A :class:`Procedure` is a tuple of :class:`Step`\\ s.  A step's stage runs until it returns
an :class:`~.context.Outcome`; ``done`` goes on to the next step (after the last one, the
procedure ends ``completed``), a name in the step's ``next`` goes where it says (another
step's label, or :data:`END`), and any other outcome is a stop: the supervisor's retract,
then the end, with that outcome as the run's final state.  Every tick of a guarded stage
goes through the safety layer first, whatever the procedure.

The paper's experiment is :func:`paper_procedure` (tare, sweep, hold, force); the
threshold calibration and the detection study are :func:`sweep_procedure` (tare, sweep,
ended by the impact or the sweep's time).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from .force_stage import Force
from .probe import Probe
from .release import Retare, release_retract
from .retract import Retract
from .settings import ExperimentSettings, SettingsError
from .stage_settings import SweepSettings
from .stages import Hold, Stage, Sweep, Tare

__all__ = ["END", "Procedure", "Step", "paper_procedure", "sweep_procedure"]

END = "end"
"""The label that ends a procedure."""


@dataclass(frozen=True)
class Step:
    """One stage of a procedure.

    Attributes
    ----------
    stage : Stage
        What runs.
    label : str
        Its name in the procedure (unique; the stage's kind if not given).
    next : mapping of str to str
        Outcome -> the label of the step it leads to, or :data:`END`.
    """

    stage: Stage
    label: str = ""
    next: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Procedure:
    """Stages in order, starting with the first.

    Parameters
    ----------
    steps : sequence of Step or Stage
        The steps; a bare stage is a step with its kind as label.
    name : str
        What the procedure is (for logs and errors).
    """

    steps: tuple[Step, ...]
    name: str = "procedure"

    def __init__(self, steps: Sequence[Step | Stage], name: str = "procedure") -> None:
        made = tuple(s if isinstance(s, Step) else Step(s) for s in steps)
        labelled: list[Step] = []
        seen: dict[str, int] = {}
        for s in made:
            label = s.label or s.stage.kind
            if not s.label and label in seen:  # a kind that repeats: sweep, sweep_2, ...
                seen[label] += 1
                label = f"{label}_{seen[label]}"
            seen.setdefault(label, 1)
            labelled.append(Step(s.stage, label, dict(s.next)))
        labels = [s.label for s in labelled]
        if not labels:
            raise SettingsError(f"Procedure {name!r}: it has no step")
        if len(set(labels)) != len(labels):
            raise SettingsError(f"Procedure {name!r}: step labels {labels} repeat")
        for s in labelled:
            for outcome, target in s.next.items():
                if target != END and target not in labels:
                    raise SettingsError(
                        f"Procedure {name!r}: step {s.label!r} sends {outcome!r} to "
                        f"{target!r}, which is no step's label (labels: {labels}, or {END!r})"
                    )
        object.__setattr__(self, "steps", tuple(labelled))
        object.__setattr__(self, "name", name)

    def index(self, label: str) -> int:
        """The position of the step labelled ``label``.

        Parameters
        ----------
        label : str
            A step's label.
        """
        for i, s in enumerate(self.steps):
            if s.label == label:
                return i
        raise KeyError(label)


def paper_procedure(settings: ExperimentSettings) -> Procedure:
    """The paper's experiment (Sec. 7): tare, sweep until the impact, hold and estimate,
    force control; done.  With ``probe_force_n`` set, the static probe between the hold and
    the force stage; with ``release_at_end``, the release and a second tare after it,
    which end ``sensor_drift`` if the bias drifted past its budget (neither in the paper).

    Parameters
    ----------
    settings : ExperimentSettings
        The settings of every stage.
    """
    probe = settings.probe
    return Procedure(
        [
            Tare(settings.tare_s),
            Sweep(settings.sweep),
            Hold(settings.hold),
            *([Probe(probe)] if probe is not None else []),
            Force(settings.force),
            *(
                [
                    Step(Retract(release_retract(settings.retract)), "release"),
                    Step(
                        Retare(settings.tare_s, settings.force_n, settings.drift_budget_pct),
                        "retare",
                        {"sensor_drift": END, "target_not_reached": END},
                    ),
                ]
                if settings.release_at_end
                else []
            ),
        ],
        name="paper" if probe is None else "paper with the static probe",
    )


def sweep_procedure(
    settings: ExperimentSettings, *, sweep: SweepSettings | None = None
) -> Procedure:
    """Tare, then sweep until the impact (the procedure ends ``completed``) or the sweep's
    timeout (it ends ``no_contact``, without a retract): the threshold calibration's free
    sweeps and the detection study.

    Parameters
    ----------
    settings : ExperimentSettings
        The tare's length and, unless ``sweep`` is given, the sweep.
    sweep : SweepSettings, optional
        The sweep, if not ``settings.sweep``.
    """
    the_sweep = Sweep(sweep if sweep is not None else settings.sweep)
    return Procedure(
        [Tare(settings.tare_s), Step(the_sweep, next={"no_contact": END})], name="sweep"
    )
