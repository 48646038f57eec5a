"""The runtime's vehicle process with the ``"ros1"`` adapter registered.

``python -m platoonlab.ros1.vehicle CONFIG INDEX ...`` takes exactly the arguments of
``python -m platoonlab.runtime.vehicle``; it only imports :mod:`platoonlab.ros1.adapter`
first, for as long as the runtime does not load adapters by name itself.
"""

from __future__ import annotations

import runpy

import platoonlab.ros1.adapter  # noqa: F401  (registers "ros1")

if __name__ == "__main__":
    runpy.run_module("platoonlab.runtime.vehicle", run_name="__main__", alter_sys=True)
