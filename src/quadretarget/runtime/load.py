"""Load estimation: the mass the stance legs carry, from the vertical momentum balance.

Over a window of ``T`` s of control ticks (step ``dt``), with ``F_k`` the world-vertical
stance force commanded at tick ``k`` (N) and ``v_z`` the CoM's vertical velocity (m/s)
measured at the window's ends, Newton's law for the whole robot gives its mass:

    sum_k F_k dt = M (g T + v_z(end) - v_z(start))

The estimate is taken into a force scale ``s`` (``s += gain (M / m - s)``, clipped to
``[min_scale, max_scale]``; ``m`` the model's mass) that the low level applies to the MPC's
stance forces: an unknown payload on the trunk (or a wrong mass in the model) is carried
without the MPC's model changing. Windows with no stance force or a near-zero
denominator give no estimate.
"""

from __future__ import annotations

from quadretarget.constants import GRAVITY
from quadretarget.control.settings import LoadSettings


class LoadEstimator:
    """The force scale of the module docstring, updated once per window."""

    def __init__(self, settings: LoadSettings, model_mass: float, dt: float) -> None:
        self.settings = settings
        self.model_mass = float(model_mass)
        self.dt = float(dt)
        self.ticks = max(1, int(round(settings.window / dt)))
        self.scale = 1.0
        self.mass = float("nan")  # kg, the last estimate
        self._impulse = 0.0
        self._n = 0
        self._v0: float | None = None

    def update(self, applied_fz: float, vz: float) -> float:
        """One tick: ``applied_fz`` N commanded at this tick (acting until the next),
        ``vz`` m/s the CoM's vertical velocity measured at this tick; returns the scale."""
        if self._v0 is None:
            self._v0 = float(vz)
        elif self._n >= self.ticks:
            self._estimate(float(vz))
            self._v0, self._impulse, self._n = float(vz), 0.0, 0
        self._impulse += float(applied_fz) * self.dt
        self._n += 1
        return self.scale

    def _estimate(self, v1: float) -> None:
        assert self._v0 is not None
        den = GRAVITY * self._n * self.dt + (v1 - self._v0)
        if self._impulse <= 0.0 or den <= 0.1 * GRAVITY * self._n * self.dt:
            return
        self.mass = self._impulse / den
        s = self.settings
        target = min(max(self.mass / self.model_mass, s.min_scale), s.max_scale)
        self.scale = min(max(self.scale + s.gain * (target - self.scale), s.min_scale),
                         s.max_scale)
