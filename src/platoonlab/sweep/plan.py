"""The runs of a sweep, computed on demand: a sequence whose items are made when asked for.

Run ``k`` is repetition ``k % repetitions`` of point ``k // repetitions``; points enumerate
the Cartesian product of the grid and list axes (the last axis fastest), crossed with the
joint samples of the random axes. Nothing is held per run but its seed (8 bytes), so a sweep
of a million runs is planned at once and the executor is fed as it goes, with progress from
the first run.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, overload

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True, slots=True)
class Run:
    """One point of the sweep: the values of every axis and its repetition."""

    run_id: str
    index: int
    values: dict[str, Any]
    repetition: int
    seed: int


def run_id(values_json: str, repetition: int) -> str:
    """A run's stable id: a hash of its values (their sorted JSON) and its repetition.

    The hashed text is ``json.dumps({"values": values, "repetition": repetition},
    sort_keys=True)``, built from the point's JSON made once for all its repetitions.
    """
    text = f'{{"repetition": {repetition}, "values": {values_json}}}'
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class RunPlan(Sequence[Run]):
    """Every run of a sweep (see the module docstring)."""

    def __init__(
        self,
        grid: dict[str, list[Any]],
        samples: dict[str, list[Any]],
        repetitions: int,
        seeds: npt.NDArray[np.int64],
    ) -> None:
        self._grid_paths = tuple(grid)
        self._grid = tuple(tuple(v) for v in grid.values())
        self._sample_paths = tuple(samples)
        self._samples = list(zip(*samples.values(), strict=True)) if samples else [()]
        self.repetitions = repetitions
        self.points = math.prod(len(v) for v in self._grid) * len(self._samples)
        if len(seeds) != self.points * repetitions:
            raise ValueError(f"{len(seeds)} seeds for {self.points * repetitions} runs")
        self._seeds = seeds

    def __len__(self) -> int:
        return self.points * self.repetitions

    def point(self, p: int) -> dict[str, Any]:
        """The axis values of point ``p``."""
        grid_index, sample = divmod(p, len(self._samples))
        picked: list[Any] = []
        for values in reversed(self._grid):
            grid_index, i = divmod(grid_index, len(values))
            picked.append(values[i])
        assignment = dict(zip(self._grid_paths, reversed(picked), strict=True))
        assignment.update(zip(self._sample_paths, self._samples[sample], strict=True))
        return assignment

    def _run(self, k: int, values: dict[str, Any], values_json: str) -> Run:
        rep = k % self.repetitions
        return Run(run_id(values_json, rep), k, values, rep, int(self._seeds[k]))

    @overload
    def __getitem__(self, k: int) -> Run: ...
    @overload
    def __getitem__(self, k: slice) -> list[Run]: ...
    def __getitem__(self, k: int | slice) -> Run | list[Run]:
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        if k < 0:
            k += len(self)
        if not 0 <= k < len(self):
            raise IndexError(f"run {k} out of range (0..{len(self) - 1})")
        values = self.point(k // self.repetitions)
        return self._run(k, values, json.dumps(values, sort_keys=True))

    def __iter__(self) -> Iterator[Run]:
        k = 0
        for p in range(self.points):
            values = self.point(p)
            values_json = json.dumps(values, sort_keys=True)
            for _ in range(self.repetitions):
                yield self._run(k, values, values_json)
                k += 1


def duplicates(values: Sequence[Any]) -> bool:
    """Whether two of ``values`` would give the same run id (equal JSON)."""
    texts = {json.dumps(v, sort_keys=True) for v in values}
    return len(texts) != len(values)
