"""The sampled closed loop linearised about rest: plant, Kalman observer and the SMC law.

Near rest the saturation is inactive and (2/pi) atan(g s) ~ (2 g / pi) s, so with atan
switching the whole loop is linear: its spectral radius below 1 is local asymptotic stability,
for the nominal plant or for a mismatched one. (sgn switching is not linear; it is left out.)
"""

from __future__ import annotations

import math

import numpy as np

from .controller import SmcController
from .discretize import zoh
from .model import BeamModel


def closed_loop_matrix(plant: BeamModel, controller: SmcController) -> np.ndarray:
    """One control period of ``[x; x_hat_prior]`` (plant state, observer prior estimate).

    With state feedback the state is ``x`` alone.

    Raises
    ------
    ValueError
        For sgn switching, which is not linear near s = 0.
    """
    law = controller.law
    if law.switching.kind != "atan":
        raise ValueError("switching: only atan switching is linear near s = 0")
    d = law.design
    # u = K_r x_r with the switching term's slope at s = 0.
    slope = law._switch_sign * law.gain_k * 2.0 / math.pi * law.switching.atan_gain
    K_r = d.u0_row + slope * d.S_r
    Phi, Gamma = zoh(plant.A, plant.B, controller.period)
    n = plant.n_states
    obs = controller.observer
    r = K_r.size
    if obs is None:
        K = K_r @ controller.design.reduced.T
        return Phi + Gamma @ K[None, :]
    m = obs.order
    E = np.zeros((m, r))
    E[:r, :r] = np.eye(r)
    L = obs.gain[:, None]
    c = obs.C
    # x_post = (I - L c) x_prior + L C_plant x ;  u = K_r E^T x_post
    post_x = L @ plant.C
    post_p = np.eye(m) - L @ c
    k_post = K_r @ E.T
    u_x = k_post @ post_x
    u_p = k_post @ post_p
    top = np.hstack([Phi + Gamma @ u_x[None, :], Gamma @ u_p[None, :]])
    bottom = np.hstack([obs.Phi @ post_x + obs.Gamma @ u_x[None, :],
                        obs.Phi @ post_p + obs.Gamma @ u_p[None, :]])
    return np.vstack([top, bottom])


def spectral_radius(plant: BeamModel, controller: SmcController) -> float:
    """Largest |eigenvalue| of :func:`closed_loop_matrix`; below 1 means locally stable."""
    return float(np.max(np.abs(np.linalg.eigvals(closed_loop_matrix(plant, controller)))))
