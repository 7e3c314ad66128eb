"""The path to the real rig: the real-time loop, the ATI Net F/T client and a served box,
ATI calibration files, the NI-DAQmx backend and the motor link of a served twin.

Nothing here knows the twin or the controller: the twin is served as hardware by
:mod:`flexantenna.experiments.serve`, and the controller talks to any
:class:`~flexantenna.backend.Backend`.
"""

__all__: list[str] = []
