"""The particle state that integrators advance and snapshots store."""

from dataclasses import dataclass, field

import numpy as np


@dataclass
class State:
    """Positions x (N, 3), velocities v (N, 3), masses m (N,), ids (N,), each
    particle's smoothing length h (N,: the kernel's support radius H; None for a scene
    without SPH), the acceleration a (N, 3) at the current positions, time t and step
    count. ``fields`` holds the per-particle quantities the effects compute (density,
    pressure, sound speed) under their names; it is empty when no effect makes any."""

    x: np.ndarray
    v: np.ndarray
    m: np.ndarray
    ids: np.ndarray
    a: np.ndarray = None
    t: float = 0.0
    step: int = 0
    fields: dict = field(default_factory=dict)
    h: np.ndarray = None

    def __post_init__(self):
        self.x = np.ascontiguousarray(self.x, dtype=np.float64)
        self.v = np.ascontiguousarray(self.v, dtype=np.float64)
        self.m = np.ascontiguousarray(self.m, dtype=np.float64)
        self.ids = np.ascontiguousarray(self.ids, dtype=np.int64)
        if self.h is not None:
            self.h = np.ascontiguousarray(self.h, dtype=np.float64)
        if self.a is None:
            self.a = np.zeros_like(self.x)

    @property
    def n(self):
        return self.x.shape[0]
