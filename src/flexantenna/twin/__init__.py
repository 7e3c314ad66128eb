"""The digital twin: a high-fidelity simulated robot behind the Backend protocol."""

from .modes import twin_frequencies_nd
from .objects import Axis, Cylinder, place_cylinder
from .plane import ContactSpring, Mode, PlaneModel
from .sensor import FTSensor
from .twin import DigitalTwin, GroundTruth

__all__ = [
    "Axis",
    "ContactSpring",
    "Cylinder",
    "DigitalTwin",
    "FTSensor",
    "GroundTruth",
    "Mode",
    "PlaneModel",
    "place_cylinder",
    "twin_frequencies_nd",
]
