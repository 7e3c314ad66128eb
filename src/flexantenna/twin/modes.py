"""The twin's own natural frequencies, from the twin's matrices (``flexantenna twin modes``)."""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ..errors import UserError
from ..params import SystemParams
from .plane import PlaneModel
from .stepper import stepped_stiffness_n_m

__all__ = ["twin_frequencies_nd"]

FloatArray = NDArray[np.float64]


def twin_frequencies_nd(
    params: SystemParams, contact_nd: float | None = None, *, modes: int = 3
) -> FloatArray:
    """First ``modes`` frequencies ``w = omega T`` of the twin's rod, motor held still.

    Parameters
    ----------
    params : SystemParams
        The rod (``params.beam``), its mesh and contact law (``params.twin``).
    contact_nd : float or None
        Contact point ``lc`` of a rigid object (the twin's contact spring), or None: free.
    modes : int
        How many frequencies.
    """
    if contact_nd is not None and not 0 < contact_nd <= 1:
        raise UserError(f"{contact_nd=} must lie in (0, 1]")
    beam = params.twin_beam
    points = () if contact_nd is None else (contact_nd * beam.length_m,)
    plane = PlaneModel(beam, params.azimuth, params.twin.rod, points)
    # The motor held: the rod's coordinates after theta_m (a compliant clamp's among them).
    K = plane.K[1:, 1:].copy()
    if contact_nd is not None:
        n_w = plane.contact_vector(contact_nd * beam.length_m)[1:]
        K += stepped_stiffness_n_m(params, params.twin.contact.stiffness_n_m) * np.outer(n_w, n_w)
    w2 = scipy.linalg.eigh(K, plane.M[1:, 1:], eigvals_only=True, subset_by_index=[0, modes - 1])
    if not np.all(np.isfinite(w2) & (w2 > 0)):
        # A node this close to the clamp makes the mesh's matrices singular to round-off.
        raise UserError(
            f"the twin's rod cannot resolve a contact at {contact_nd=}: it is too close to "
            "the clamp for its mesh"
        )
    # Nondimensional on the controller's scales (its beam), so that a rod unlike the model
    # shows as a different w, not as a different time scale.
    return np.asarray(params.beam.scales.to_nd(np.sqrt(w2), "frequency"), dtype=np.float64)
