"""The simulated beam: its state, exact zero-order-hold steps and its outputs."""

from __future__ import annotations

import math

import numpy as np

from .discretize import ZohCache
from .model import BeamModel


class BeamPlant:
    """The full FEM beam, stepped exactly with the actuator voltage held over each step.

    Parameters
    ----------
    model : BeamModel
    x0 : ndarray, optional
        Initial state; ``model.x0`` (the configured tip release) by default.
    sensor_noise_std : float
        Standard deviation, V, of white noise added to :attr:`sensor_voltage` (0: none).
    seed : int, optional
        Seed of the noise generator.
    """

    def __init__(self, model: BeamModel, x0: np.ndarray | None = None,
                 sensor_noise_std: float = 0.0, seed: int | None = None):
        if not (sensor_noise_std >= 0 and math.isfinite(sensor_noise_std)):
            raise ValueError(f"sensor_noise_std: {sensor_noise_std!r} V; allowed >= 0")
        self.model = model
        self._x0 = np.array(model.x0 if x0 is None else x0, dtype=float)
        self._zoh = ZohCache(model.A, model.B)
        self._gamma_u = np.empty(model.n_states)
        self.sensor_noise_std = float(sensor_noise_std)
        self._rng = np.random.default_rng(seed)
        self.reset()

    def reset(self) -> None:
        """Back to the initial state at t = 0."""
        self._x = self._x0.copy()
        self.t = 0.0
        self.steps = 0

    def step(self, u: float, dt: float) -> None:
        """Advance by ``dt`` seconds with the actuator voltage ``u`` (V) held constant.

        Raises
        ------
        ValueError
            If ``u`` is not finite or ``dt`` is not a positive number; the state is untouched.
        """
        if not math.isfinite(u):
            raise ValueError(f"u: {u!r} V is not finite")
        Phi, Gamma = self._zoh(dt)
        np.multiply(Gamma[:, 0], u, out=self._gamma_u)
        self._x = Phi @ self._x
        self._x += self._gamma_u
        self.t += dt
        self.steps += 1

    @property
    def x(self) -> np.ndarray:
        """A copy of the state ``[q; dq/dt]`` (m, rad, m/s, rad/s)."""
        return self._x.copy()

    @property
    def tip_displacement(self) -> float:
        """Tip deflection, m."""
        return float(self.model.tip_row @ self._x)

    @property
    def sensor_voltage(self) -> float:
        """Piezo sensor voltage, V (with the configured noise)."""
        y = float(self.model.C[0] @ self._x)
        if self.sensor_noise_std:
            y += self.sensor_noise_std * float(self._rng.standard_normal())
        return y
