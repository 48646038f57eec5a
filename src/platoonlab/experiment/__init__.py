"""Experiments: import recorded runs, put them on one clock, identify the real platoon and
compare it with the simulation of the same config (``platoonlab identify``/``compare``).

- :mod:`~platoonlab.experiment.tracks`: what a recorded run is, format-free: a
  :class:`Recording` of vehicle tracks (time series per signal) and V2V link tracks;
- :mod:`~platoonlab.experiment.topics`: which topic/field is which signal (presets);
- :mod:`~platoonlab.experiment.align`: clock offsets and resampling on one grid;
- :mod:`~platoonlab.experiment.identify`: tau, V2V delay/loss, sensor noise;
- :mod:`~platoonlab.experiment.identified`: the identified platoon as a config (TOML);
- :mod:`~platoonlab.experiment.compare`: replay the leader in the simulator, errors per vehicle;
- :mod:`~platoonlab.experiment.stability`: empirical string stability |E_i/E_{i-1}|(jω).

Reading recordings is in :mod:`platoonlab.io.recording_reader`, writing them as bags in
:mod:`platoonlab.io.recording_writer`, figures in :mod:`platoonlab.plot.experiment`.
"""

from __future__ import annotations

from platoonlab.experiment.tracks import LinkTrack, Recording, Series, VehicleTrack

__all__ = ["LinkTrack", "Recording", "Series", "VehicleTrack"]
# The heavier parts (scipy, the simulator) are imported from their modules on use:
# experiment.align.align, experiment.identify.identify, experiment.compare.compare.
