"""The static probe's channels and their fusion, computed beside the loop
(:class:`~.probe.Probe` hands them its windows): the hold's load and the press's, fitted
through the ring (:mod:`.channels`), the lever arm and the compliance between them, fused
with the ring's frequency (:mod:`.fusion`)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .channels import (
    ContactChannels,
    StaticChannels,
    interpolated_level,
    load_level,
    static_channels,
    weight_shift_rad,
)
from .context import RunContext
from .estimator import ContactEstimate, ring_frequency_std_rad_s
from .fusion import fuse_contact
from .levels import LoadLevel
from .ramp import ramp_channels
from .stage_settings import ProbeSettings

__all__ = [
    "HOLD_LEVEL_S",
    "ProbeInputs",
    "fuse_probe",
    "probe_channels",
]

MIN_WINDOW_SAMPLES = 8
"""The fewest samples a probe's window is fitted on (a level's fit takes seven
coefficients)."""
HOLD_LEVEL_S = 0.3
"""The hold's load is measured over the last 0.3 s of its window (the ring has decayed
most there)."""


@dataclasses.dataclass(frozen=True)
class ProbeInputs:
    """What the job beside the loop reads (the loop changes none of it meanwhile)."""

    estimate: ContactEstimate
    hold: tuple[np.ndarray, np.ndarray, np.ndarray]
    press: tuple[np.ndarray, np.ndarray, np.ndarray]
    sample_time_s: float
    contact_grid_m: np.ndarray
    w1_rad_s: np.ndarray
    flexural_rigidity_nm2: float
    flexural_rigidity_rel_std: float
    clamp_compliance_rad_per_nm: float
    length_m: float
    weight_n_per_m: float
    tip_weight_n: float
    softest_object_n_per_m: float
    again: tuple[np.ndarray, np.ndarray, np.ndarray] | None
    fraction: float
    ramp: bool

    @classmethod
    def of(
        cls,
        ctx: RunContext,
        press: tuple[np.ndarray, np.ndarray, np.ndarray],
        st: ProbeSettings,
        *,
        again: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
        fraction: float = math.nan,
    ) -> ProbeInputs:
        """What the job needs, taken from the run.

        Parameters
        ----------
        ctx : RunContext
            The run (its hold's window and estimate, the robot's model, the tables).
        press : tuple of ndarray
            The press's torque (N m), force (N) and angle (rad).
        st : ProbeSettings
            The probe's settings.
        again : tuple of ndarray, optional
            The hold's load measured again after the press.
        fraction : float
            Where the press's middle lies between the hold's two measurements (0-1).
        """
        assert ctx.estimate is not None and ctx.hold_window is not None
        assert ctx.hold_angle_rad is not None
        tables = ctx.config.tables
        n = max(3, round(HOLD_LEVEL_S / ctx.sample_time_s))
        torque, force = ctx.hold_window
        hold = (torque, force, ctx.hold_angle_rad)
        w1 = tables.w1_exact_rad_s if st.estimator == "exact" else tables.w1_rad_s
        beam = ctx.robot.beam
        g = ctx.robot.gravity_m_s2 if ctx.axis_index == 1 else 0.0
        return cls(
            estimate=ctx.estimate,
            hold=(hold[0], hold[1][-n:], hold[2][-n:]),
            press=press,
            sample_time_s=ctx.sample_time_s,
            contact_grid_m=tables.contact_nd * tables.params.beam.length_m,
            w1_rad_s=w1,
            flexural_rigidity_nm2=beam.flexural_rigidity_nm2,
            flexural_rigidity_rel_std=beam.flexural_rigidity_rel_std,
            clamp_compliance_rad_per_nm=beam.clamp_compliance_rad_per_nm,
            length_m=beam.length_m,
            weight_n_per_m=beam.linear_density_kg_m * g,
            tip_weight_n=beam.tip_mass_kg * g,
            softest_object_n_per_m=st.probe_softest_object_n_per_m,
            again=again,
            fraction=fraction,
            ramp=st.probe_ramp,
        )

    def run(self) -> ContactChannels | None:
        """The channels and their fusion (:func:`probe_channels`); None where a window is
        too short to fit (a measurement set shorter than a few samples)."""
        windows = [self.press, self.hold, *([self.again] if self.again is not None else [])]
        if min(min(np.size(x) for x in w) for w in windows) < MIN_WINDOW_SAMPLES:
            return None
        return probe_channels(
            self.estimate,
            self.hold,
            self.press,
            self.sample_time_s,
            self.contact_grid_m,
            self.w1_rad_s,
            self.flexural_rigidity_nm2,
            length_m=self.length_m,
            weight_n_per_m=self.weight_n_per_m,
            tip_weight_n=self.tip_weight_n,
            flexural_rigidity_rel_std=self.flexural_rigidity_rel_std,
            clamp_compliance_rad_per_nm=self.clamp_compliance_rad_per_nm,
            softest_object_n_per_m=self.softest_object_n_per_m,
            hold_again=self.again,
            hold_again_fraction=self.fraction,
            along_turn=self.ramp,
        )


def probe_channels(
    estimate: ContactEstimate,
    hold: tuple[np.ndarray, np.ndarray, np.ndarray],
    press: tuple[np.ndarray, np.ndarray, np.ndarray],
    sample_time_s: float,
    contact_grid_m: np.ndarray,
    w1_rad_s: np.ndarray,
    flexural_rigidity_nm2: float,
    *,
    length_m: float = math.nan,
    weight_n_per_m: float = 0.0,
    tip_weight_n: float = 0.0,
    flexural_rigidity_rel_std: float = 0.0,
    clamp_compliance_rad_per_nm: float = 0.0,
    softest_object_n_per_m: float = math.inf,
    hold_again: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    hold_again_fraction: float = math.nan,
    along_turn: bool = False,
) -> ContactChannels | None:
    """The probe's channels and their fusion (beside the loop).

    Parameters
    ----------
    estimate : ContactEstimate
        The hold's estimate (its frequency and candidates).
    hold : tuple of ndarray
        The hold window's whole torque (for the frequency's deviation), and its last part's
        force and angle; the torque's last part is taken to match them.
    press : tuple of ndarray
        The probe's torque (N m), force (N) and angle (rad) over its measurement.
    sample_time_s : float
        Sampling time (s).
    contact_grid_m, w1_rad_s : ndarray, shape (C,)
        The frequency table: contact points (m) and first pinned frequencies (rad/s).
    flexural_rigidity_nm2 : float
        The rod's ``EI`` of the controller's model (N m^2).
    length_m : float
        Its length (m), for the weight's share.
    weight_n_per_m : float
        Its weight per length where the probe turns it against gravity (the elevation's
        ``rho g``; N/m), 0 where not: the sag the weight's change between the loads
        takes away from the turn (:func:`~.channels.weight_shift_rad`) is given back.
    tip_weight_n : float
        The tip mass's weight there (N; 0: none, or not the elevation).
    flexural_rigidity_rel_std : float
        How uncertain that ``EI`` is (relative standard deviation; 0: exact).
    clamp_compliance_rad_per_nm : float
        The clamp's ``1 / k`` in the controller's model (rad / N m; 0: rigid): the
        compliance channel takes it off.
    softest_object_n_per_m : float
        The softest object expected (N/m; ``inf``: rigid only): what an object read as
        rigid may still yield (:func:`~.fusion.fuse_contact`'s ``compliance_softness_m3``).
    hold_again : tuple of ndarray, optional
        The hold's load measured again after the press (torque, force, angle); the hold's
        level is then the two measurements interpolated to the press's instant
        (:func:`~.channels.interpolated_level`).
    hold_again_fraction : float
        Where the press's middle lies between the two measurements' middles (0-1).
    along_turn : bool
        ``press`` is the turn onto the contact and its settling, and the channels are its
        slopes (:func:`~.ramp.ramp_channels`); the hold gives only its torque then.
    """
    torque_hold, force_hold, angle_hold = hold
    if along_turn:
        # The pinned ring lies within the table's frequencies (a soft object's lower).
        band = (0.5 * float(np.min(w1_rad_s)), 1.2 * float(np.max(w1_rad_s)))
        static, start, end = ramp_channels(
            *press, sample_time_s, band, flexural_rigidity_nm2,
            length_m=length_m, weight_n_per_m=weight_n_per_m, tip_weight_n=tip_weight_n,
            clamp_compliance_rad_per_nm=clamp_compliance_rad_per_nm,
            flexural_rigidity_rel_std=flexural_rigidity_rel_std,
        )  # fmt: skip
        return fuse_probe(
            estimate, torque_hold, start, end, static, sample_time_s, contact_grid_m,
            w1_rad_s, flexural_rigidity_nm2, softest_object_n_per_m=softest_object_n_per_m,
        )  # fmt: skip
    n = force_hold.size
    w = 2 * math.pi * estimate.frequency_hz
    a = load_level(torque_hold[-n:], force_hold, angle_hold, sample_time_s, w)
    if hold_again is not None:
        a = interpolated_level(a, load_level(*hold_again, sample_time_s, w), hold_again_fraction)
    b = load_level(*press, sample_time_s, w)
    rod = {
        "flexural_rigidity_rel_std": flexural_rigidity_rel_std,
        "clamp_compliance_rad_per_nm": clamp_compliance_rad_per_nm,
    }
    static = static_channels(a, b, flexural_rigidity_nm2, **rod)
    if weight_n_per_m or tip_weight_n:
        # The weight's sag at the contact the compliance gives, once (its share is small).
        ca, cb = math.cos(a.angle_rad), math.cos(b.angle_rad)
        shift = weight_shift_rad(
            static.contact_compliance_m, length_m, flexural_rigidity_nm2,
            weight_n_per_m * ca, weight_n_per_m * cb,
            tip_weight_a_n=tip_weight_n * ca, tip_weight_b_n=tip_weight_n * cb,
            clamp_compliance_rad_per_nm=clamp_compliance_rad_per_nm,
        )  # fmt: skip
        if math.isfinite(shift):
            static = static_channels(
                a, b, flexural_rigidity_nm2, weight_shift_rad=shift, **rod
            )  # fmt: skip
    return fuse_probe(
        estimate, torque_hold, a, b, static, sample_time_s, contact_grid_m, w1_rad_s,
        flexural_rigidity_nm2, softest_object_n_per_m=softest_object_n_per_m,
    )  # fmt: skip


def fuse_probe(
    estimate: ContactEstimate,
    hold_torque_nm: np.ndarray,
    a: LoadLevel,
    b: LoadLevel,
    static: StaticChannels,
    sample_time_s: float,
    contact_grid_m: np.ndarray,
    w1_rad_s: np.ndarray,
    flexural_rigidity_nm2: float,
    *,
    softest_object_n_per_m: float = math.inf,
) -> ContactChannels | None:
    """The static channels fused with the hold's frequency (None: no estimate).

    Parameters
    ----------
    estimate : ContactEstimate
        The hold's estimate (its frequency and candidates).
    hold_torque_nm : ndarray
        The hold window's torque (for the frequency's deviation).
    a, b : LoadLevel
        The two loads (or the turn's two ends), for the record.
    static : StaticChannels
        The lever arm and the compliance.
    sample_time_s : float
        Sampling time (s).
    contact_grid_m, w1_rad_s : ndarray, shape (C,)
        The frequency table.
    flexural_rigidity_nm2 : float
        The rod's ``EI`` (N m^2).
    softest_object_n_per_m : float
        The softest object expected (N/m; ``inf``: rigid only).
    """
    torque_hold = hold_torque_nm
    w = 2 * math.pi * estimate.frequency_hz
    sigma_w = (
        ring_frequency_std_rad_s(torque_hold, sample_time_s, w)
        if math.isfinite(w) and w > 0
        else math.nan
    )
    # All three channels on an object that reads as rigid; where they disagree, the
    # frequency is left out first (a soft or moving contact shifts the ring, whose table
    # pins the rod rigidly), then the compliance (it holds the object's too): the lever
    # arm, which holds neither, is left.  A compliant object: the lever arm alone.
    rigid = static.object_rigid
    lever = {"lever_m": static.lever_m, "lever_std_m": static.lever_std_m}
    # An object read as rigid may still be as soft as the softest one expected, or as
    # the press's bound on its compliance allows, whichever is stiffer.
    bound = static.object_stiffness_min_n_per_m
    c_max = min(1.0 / softest_object_n_per_m, 1.0 / bound if bound > 0 else math.inf)
    compliance = {
        "compliance_m": static.contact_compliance_m,
        "compliance_std_m": static.contact_compliance_std_m,
        "compliance_softness_m3": 3.0 * flexural_rigidity_nm2 * c_max,
    }
    frequency = {"frequency_rad_s": w, "frequency_std_rad_s": sigma_w}
    tries = [{**frequency, **lever, **compliance}, {**lever, **compliance}] if rigid else []
    fusion = None
    for channels in [*tries, lever]:
        fusion = fuse_contact(contact_grid_m, w1_rad_s, **channels)
        if fusion.agree:
            break
    assert fusion is not None
    if not math.isfinite(fusion.contact_m):
        return None
    cands = estimate.candidates_m
    freq_contact = min(cands, key=lambda c: abs(c - fusion.contact_m)) if cands else math.nan
    return ContactChannels(a, b, static, fusion, freq_contact, sigma_w, math.nan)
