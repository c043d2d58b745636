"""Steady-state discrete Kalman filter on a balanced model, driven by the sensor voltage.

The paper's controller reads the reduced states straight from the simulation; a rig only has
the sensor voltage. A filter on the 3-state model fails (its third state is half of the mode-4
pair, see README), so the filter runs on ``order`` >= 12 balanced states and the SMC takes the
first 3 of them, which are the same coordinates as the 3-state truncation's.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from .discretize import zoh
from .reduction import BalancedTruncation


class KalmanObserver:
    """``x_hat`` of a balanced truncation, updated once per control period.

    Measurement update with the sample y[k], then the control u[k] is computed from the
    posterior, then the time update with u[k] over the period.

    Parameters
    ----------
    reduced : BalancedTruncation
        The filter's model.
    period : float
        Control period, s.
    process_noise : float
        Variance, V^2, of a fictitious disturbance entering like the actuator voltage; it
        stands for the truncated dynamics.
    measurement_noise : float
        Variance of the sensor voltage noise, V^2.
    """

    def __init__(self, reduced: BalancedTruncation, period: float, process_noise: float,
                 measurement_noise: float):
        self.Phi, self.Gamma = zoh(reduced.A, reduced.B, period)
        self.C = reduced.C
        Q = process_noise * (self.Gamma @ self.Gamma.T)
        R = np.array([[measurement_noise]])
        # Prior covariance of the steady-state filter (the DARE of the dual problem).
        P = scipy.linalg.solve_discrete_are(self.Phi.T, self.C.T, Q, R)
        self.gain = (P @ self.C.T / (self.C @ P @ self.C.T + R)).ravel()
        self._c = self.C.ravel()
        self._gamma = self.Gamma.ravel()
        self.reset()

    @property
    def order(self) -> int:
        """Number of estimated balanced states."""
        return self._c.size

    def reset(self) -> None:
        """Forget the estimate (zero state, the filter knows nothing of the release)."""
        self.x_prior = np.zeros(self.order)
        self.x_post = np.zeros(self.order)

    def correct(self, y: float) -> np.ndarray:
        """Measurement update with the sensor voltage ``y`` (V); returns the posterior estimate."""
        innovation = y - float(self._c @ self.x_prior)
        self.x_post = self.x_prior + self.gain * innovation
        return self.x_post

    def predict(self, u: float) -> None:
        """Time update over one period with the actuator voltage ``u`` (V) held."""
        self.x_prior = self.Phi @ self.x_post + self._gamma * u
