"""Uneven ground for the MuJoCo simulator: a seeded height field of a given RMS height.

Heights are Gaussian white noise smoothed by a Gaussian of ``correlation`` m and scaled so
that their RMS over the rough part (beyond ``flat_radius + blend`` from the origin) is
exactly the requested one; within ``flat_radius`` of the world origin the ground is flat
at z = 0 (every run starts there: the stand-up puts its feet on z = 0) and a smoothstep
blends the two. Settings: preset ``terrain_default.yaml``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadretarget.config import load_preset
from quadretarget.errors import QuadretargetError


@dataclass(frozen=True)
class TerrainSettings:
    """The height field's geometry (see the module docstring); lengths in m."""

    half_size: float
    resolution: float
    correlation: float
    flat_radius: float
    blend: float
    depth: float

    def __post_init__(self) -> None:
        if min(self.half_size, self.resolution, self.depth) <= 0 or self.correlation < 0:
            raise ValueError("terrain: half_size, resolution, depth > 0, correlation >= 0")
        if self.flat_radius < 0 or self.blend <= 0:
            raise ValueError("terrain: flat_radius >= 0, blend > 0")


@dataclass(frozen=True)
class Terrain:
    """A height field: ``heights`` (n, n) m on a square grid of ``half_size`` m half-width
    centred on the world origin (row i: y, column j: x, both from -half_size to
    +half_size); ``rms``: the requested RMS height; ``depth``: MuJoCo's base below the
    lowest point."""

    heights: np.ndarray
    half_size: float
    rms: float
    depth: float

    def height_at(self, x: float, y: float) -> float:
        """Ground height at world (x, y), m: the nearest grid point's (0 outside)."""
        n = self.heights.shape[0]
        j = int(round((x + self.half_size) / (2 * self.half_size) * (n - 1)))
        i = int(round((y + self.half_size) / (2 * self.half_size) * (n - 1)))
        if not (0 <= i < n and 0 <= j < n):
            return 0.0
        return float(self.heights[i, j])


def terrain_settings(name: str = "terrain_default") -> TerrainSettings:
    return load_preset(TerrainSettings, name)


def make_terrain(rms: float, seed: int, settings: TerrainSettings | None = None) -> Terrain:
    """The height field of RMS height ``rms`` m (> 0) drawn with ``seed``."""
    from scipy.ndimage import gaussian_filter

    if not (np.isfinite(rms) and rms > 0):
        raise QuadretargetError(f"terrain RMS height must be > 0 m, got {rms}")
    s = settings or terrain_settings()
    n = int(round(2 * s.half_size / s.resolution)) + 1
    rng = np.random.default_rng(seed)
    h = gaussian_filter(rng.standard_normal((n, n)), s.correlation / s.resolution, mode="wrap")
    axis = np.linspace(-s.half_size, s.half_size, n)
    r = np.hypot(axis[None, :], axis[:, None])
    u = np.clip((r - s.flat_radius) / s.blend, 0.0, 1.0)
    w = u * u * (3.0 - 2.0 * u)
    rough = w >= 1.0
    h = h - h[rough].mean()
    h = h * (rms / float(np.sqrt(np.mean(h[rough] ** 2))))
    return Terrain(heights=h * w, half_size=s.half_size, rms=float(rms), depth=s.depth)
