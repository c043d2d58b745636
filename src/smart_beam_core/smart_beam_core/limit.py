"""
The physical limit: the best any input sequence could do on a plant, with perfect knowledge.

Over all voltage sequences held every control period with ``|u| <= voltage_limit``, starting from
the plant's initial state ``model.x0``, two linear programs in the held voltages give

(a) the smallest peak ``|tip|`` over a time window (one LP: minimise ``t``, ``-t <= tip_i <= t``),
(b) the earliest time after which ``|tip|`` stays within a band to the end of the run
    (bisection on that time, one feasibility LP per step).

Both are evaluated on the plant-step grid exactly as :func:`experiment.summarize` evaluates a
simulated run (same sample instants, same window, settling time = the last sample at or above the
band), so the settling time of any law on that plant is never below (b): see doc/limit.md.

Formulation. The tip at plant sample ``i`` is ``free_i + sum_k g[i - n k] u_k`` (``n`` plant steps
per period, ``g`` the response to one held period, both from the exact ZOH steps the plant takes).
Only the rows of a window are constrained; the inputs before the window act on it through the
state at the window's first control instant, which enters as 24 auxiliary variables tied to them
by 24 equality rows (condensing), so an LP has a few hundred thousand non-zeros at most.

Settling (b) is bracketed by two kinds of LP at the same candidate index ``j`` (last sample
allowed at or above the band):

- relaxed: ``|tip_i| <= band`` only for ``i`` in ``(j, j + W]``; infeasible => no input settles by
  ``t_j`` (dropping constraints only enlarges the feasible set), a lower bound;
- certified: the same rows, the input zero after the window, the free tail ``|tip_i| < band`` to
  the end of the run (rows added until a full simulation of the found input passes); feasible =>
  an input that settles by ``t_j`` exists, an upper bound.

When both meet at the bisection's result (every case measured), the limit is exact on the grid;
otherwise the lower bound is returned and ``inputs['settling_upper_bound_s']`` says how far.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import hashlib
import json
import math
import os
from pathlib import Path
import sys
import time

import numpy as np
from scipy.optimize import linprog
import scipy.sparse as sp

from .closed_loop import PeriodStepper, sample_times, steps_per_period
from .constants import CONTROL_PERIOD_S, PLANT_STEP_S, VOLTAGE_LIMIT_V
from .model import BeamModel

# mm per m: every LP row is in millimetres of tip, every input scaled to [-1, 1].
_MM = 1e3
# Certified rows keep this margin (mm) inside the band so that the LP's feasibility tolerance
# (1e-7 in these units) cannot carry a certified trajectory onto or over the band.
_CERT_MARGIN_MM = 1e-6
_LP_TOLERANCE_MM = 1e-7
# Powers of the one-step matrix formed at once when the tip rows are tabulated.
_CHUNK = 64
# s, for the first and the second method of an LP; one neither settles decides nothing.
_LP_TIME_LIMITS_S = (10.0, 60.0)
# Part of the cache key: bump when the formulation changes what a result is.
_ALGORITHM = 'smart_beam limit v2'


@dataclass(frozen=True)
class PhysicalLimit:
    """
    The physical limit of one plant.

    Attributes
    ----------
    min_tip_peak_2p4_2p6_mm : float
        Smallest achievable peak ``|tip|`` over the window (default 2.4-2.6 s), mm.
    min_settling_time_0p2mm_s : float or None
        Earliest achievable settling time to the band (default 0.2 mm), s, on the plant-step grid;
        None when no admissible input brings the tip into the band by the end of the run.
    inputs : dict
        Everything the figures depend on (plant scales, grid, limits) and how they were solved.

    """

    min_tip_peak_2p4_2p6_mm: float
    min_settling_time_0p2mm_s: float | None
    inputs: dict

    def to_json(self) -> dict:
        """Return the figures and the inputs, JSON-ready."""
        return {
            'min_tip_peak_2p4_2p6_mm': self.min_tip_peak_2p4_2p6_mm,
            'min_settling_time_0p2mm_s': self.min_settling_time_0p2mm_s,
            'inputs': dict(self.inputs),
        }


def _check(name: str, value: float, ok: bool, allowed: str) -> float:
    if not ok:
        raise ValueError(f'{name}: {value!r}; allowed {allowed}')
    return float(value)


class LimitProblem:
    """
    Responses of one plant on the plant-step grid, and the LPs built on them.

    Parameters
    ----------
    model : BeamModel
        The plant (its A, B, tip row and initial state).
    period, plant_step, duration : float
        Control period, plant step (dividing the period) and run length, s; the grid is the one
        :func:`experiment.simulate` steps on.
    voltage_limit : float
        V, ``|u| <= voltage_limit``.
    actuator_gain_scale : float
        Factor on B.

    """

    def __init__(self, model: BeamModel, period: float = CONTROL_PERIOD_S,
                 plant_step: float = PLANT_STEP_S, duration: float = 10.0,
                 voltage_limit: float = VOLTAGE_LIMIT_V,
                 actuator_gain_scale: float = 1.0):
        fin = math.isfinite
        _check('period', period, period > 0 and fin(period), '> 0 s')
        _check('plant_step', plant_step, plant_step > 0 and fin(plant_step), '> 0 s')
        _check('duration', duration, duration > 0 and fin(duration), '> 0 s')
        _check('voltage_limit', voltage_limit, voltage_limit >= 0 and fin(voltage_limit), '>= 0 V')
        _check('actuator_gain_scale', actuator_gain_scale,
               actuator_gain_scale > 0 and fin(actuator_gain_scale), '> 0')
        n_sub = steps_per_period(period, plant_step)
        self.model = model
        self.period, self.plant_step, self.n_sub = float(period), float(plant_step), n_sub
        self.voltage_limit = float(voltage_limit)
        self.n_periods = math.ceil(duration / period - 1e-9)
        self.n_samples = self.n_periods * n_sub + 1
        # The LP's inputs are u / v_scale in [-bound, bound] (bound 0 for a zero voltage limit).
        self.v_scale = self.voltage_limit if self.voltage_limit > 0 else 1.0
        self.v_bound = self.voltage_limit / self.v_scale
        # The period map and the samples of a period: the core's stepper, period matrices.
        self.stepper = PeriodStepper(model, period, plant_step, actuator_gain_scale)
        self.Phi = self.stepper.Phi_step
        self.Phi_p, self.Gamma_p = self.stepper.Phi, self.stepper.Gamma
        N = self.n_samples
        # Sample times accumulated as BeamPlant.t is, so that windows and settling instants
        # are the very floats summarize() sees for a simulated run.
        self.t = sample_times(N, plant_step)
        row = model.tip_row * _MM
        n = model.n_states
        # r[m] = tip row after m free steps (in chunks of _CHUNK products); every response below
        # is a product of these rows with a state.
        powers = np.empty((_CHUNK, n, n))
        powers[0] = np.eye(n)
        for m in range(1, _CHUNK):
            powers[m] = powers[m - 1] @ self.Phi
        self.r = np.empty((N, n))
        base = row
        for i0 in range(0, N, _CHUNK):
            chunk = base @ powers
            self.r[i0:i0 + _CHUNK] = chunk[:N - i0]
            base = chunk[-1] @ self.Phi
        self.free = self.r @ model.x0
        # g[m]: the tip after m plant steps of a unit input held from t = 0 (the first period
        # from the stepper's sample map, later ones the free response of the state it leaves).
        self.g = np.zeros(N)
        first = np.concatenate([[0.0], self.stepper.tip_inputs * _MM])
        self.g[:n_sub + 1] = first[:N]
        self.g[n_sub + 1:] = self.r[1:N - n_sub] @ self.Gamma_p
        # States at the control instants: free from x0, and after one unit period at k = 0.
        self.x_free = np.empty((self.n_periods + 1, n))
        self.x_pulse = np.zeros((self.n_periods + 1, n))
        xf, xp = model.x0.astype(float).copy(), self.Gamma_p.copy()
        for k in range(self.n_periods + 1):
            self.x_free[k] = xf
            xf = self.Phi_p @ xf
            if k >= 1:
                self.x_pulse[k] = xp
                xp = self.Phi_p @ xp
        # Auxiliary state variables in scaled modal coordinates (each mode's pair in mm of tip):
        # in physical coordinates the entries span ten decades and the LP's scaling suffers.
        modal = model.modal_realization()
        nd = n // 2
        w = np.abs(row @ modal.to_physical)[:nd]
        w = np.where(w > 0, w, 1.0)
        w = np.concatenate([w, w])
        self.S = w[:, None] * modal.from_physical
        self.S_inv = modal.to_physical / w[None, :]
        self.lp_count = 0
        self.lp_seconds = 0.0

    # -- responses -------------------------------------------------------------------------

    def tip_mm(self, u: np.ndarray) -> np.ndarray:
        """Tip (mm) at every sample for held voltages ``u`` (V, zero after the last given)."""
        u_all = np.zeros(self.n_periods)
        u = np.asarray(u, float)[:self.n_periods]
        u_all[:u.size] = u
        return self.stepper.held_response(u_all) * _MM

    # -- LP blocks -------------------------------------------------------------------------

    def _state_rows(self, k_s: int, n_inputs: int):
        """24 equality rows ``z - S sum_{k<k_s} Psi_{k_s-1-k} u_k = S x_free[k_s]`` (dense)."""
        Psi = self.x_pulse[k_s:0:-1] if k_s > 0 else np.zeros((0, self.model.n_states))
        coef_u = -(self.S @ Psi.T) * self.v_scale  # (n, k_s)
        block = np.zeros((self.model.n_states, n_inputs))
        block[:, :k_s] = coef_u
        return block, self.S @ self.x_free[k_s]

    def _window_rows(self, rows: np.ndarray, k_s: int, n_inputs: int):
        """Tip (mm) at samples ``rows`` (all >= n k_s) as sparse rows on [inputs, z_s]."""
        i_s = k_s * self.n_sub
        z_coef = self.r[rows - i_s] @ self.S_inv
        k_hi = -(-rows // self.n_sub)  # inputs k < ceil(i / n) act on sample i
        ks = [np.arange(k_s, kh) for kh in k_hi]
        cols = np.concatenate(ks) if ks else np.zeros(0, int)
        rr = np.repeat(np.arange(rows.size), [len(k) for k in ks])
        lag = rows[rr] - self.n_sub * cols
        u_part = sp.csr_matrix((self.g[lag] * self.v_scale, (rr, cols)),
                               shape=(rows.size, n_inputs))
        return sp.hstack([u_part, sp.csr_matrix(z_coef)]).tocsr()

    def _solve(self, c, A, lb, ub, bounds_lo, bounds_hi, methods=('highs-ipm', 'highs-ds')):
        """
        ``min c x`` subject to ``lb <= A x <= ub`` (equal sides: equality) and the bounds.

        ``methods`` are tried in turn until one solves or proves infeasibility, each within
        its time limit. The feasibility LPs take the interior point method (with crossover)
        first: on the nearly infeasible ones a bisection ends on, dual simplex and milp took
        minutes. The peak LP, degenerate where the peak can be made zero, is the opposite.
        """
        t0 = time.perf_counter()
        A = sp.csr_matrix(A)
        eq = lb == ub
        lo_rows = ~eq & np.isfinite(lb)
        hi_rows = ~eq & np.isfinite(ub)
        A_ub = sp.vstack([A[hi_rows], -A[lo_rows]]).tocsr()
        b_ub = np.concatenate([ub[hi_rows], -lb[lo_rows]])
        bounds = np.column_stack([bounds_lo, bounds_hi])
        for method, limit_s in zip(methods, _LP_TIME_LIMITS_S):
            res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A[eq], b_eq=lb[eq], bounds=bounds,
                          method=method, options={'time_limit': limit_s})
            if res.status in (0, 2):  # optimal, infeasible
                break
        self.lp_seconds += time.perf_counter() - t0
        self.lp_count += 1
        return res

    # -- (a) the smallest peak over a window -----------------------------------------------

    def min_peak(self, lo: float, hi: float) -> tuple[float, np.ndarray]:
        """Smallest peak |tip| (mm) over the samples in [lo, hi] s, and inputs (V) achieving it."""
        rows = np.nonzero((self.t >= lo - 1e-12) & (self.t <= hi + 1e-12))[0]
        if rows.size == 0 or self.t[0] > lo + 1e-9 or self.t[-1] < hi - 1e-9:
            raise ValueError(f'window: [{lo!r}, {hi!r}] s; allowed inside the run '
                             f'[0, {self.t[-1]:.6g}] s')
        k_s = int(rows[0]) // self.n_sub
        K = -(-int(rows[-1]) // self.n_sub)
        n = self.model.n_states
        eq, beq = self._state_rows(k_s, K)
        W = self._window_rows(rows, k_s, K)
        nv = K + n + 1
        one = sp.csr_matrix(np.ones((rows.size, 1)))
        A = sp.vstack([
            sp.hstack([sp.csr_matrix(eq), sp.eye(n), sp.csr_matrix((n, 1))]),
            sp.hstack([W, -one]),  # tip_i - t <= 0
            sp.hstack([W, one]),   # tip_i + t >= 0
        ]).tocsr()
        inf = np.inf
        lb = np.concatenate([beq, np.full(rows.size, -inf), np.zeros(rows.size)])
        ub = np.concatenate([beq, np.zeros(rows.size), np.full(rows.size, inf)])
        c = np.zeros(nv)
        c[-1] = 1.0
        blo = np.concatenate([np.full(K, -self.v_bound), np.full(n, -inf), [0.0]])
        bhi = np.concatenate([np.full(K, self.v_bound), np.full(n, inf), [inf]])
        res = self._solve(c, A, lb, ub, blo, bhi, methods=('highs-ds', 'highs-ipm'))
        if res.status != 0:
            raise RuntimeError(f'HiGHS: the peak LP has no solution ({res.message})')
        return float(res.x[-1]), res.x[:K] * self.v_scale

    # -- (b) settling ----------------------------------------------------------------------

    def _settle_lp(self, j: int, end: int, band_mm: float, tail_rows=None):
        """
        Find inputs keeping |tip_i| <= band for j < i <= end (then 0 V, tail rows on the free tail).

        Returns ``(status, inputs in V)``: status 0 solved, 2 infeasible, other: undecided
        (inputs None unless solved).
        """
        n = self.model.n_states
        rows = np.arange(j + 1, end + 1)
        k_s = (j + 1) // self.n_sub
        if tail_rows is None:
            K = -(-end // self.n_sub)
        else:
            K = end // self.n_sub
            assert K * self.n_sub == end
        eq, beq = self._state_rows(k_s, K)
        blocks = [sp.hstack([sp.csr_matrix(eq), sp.eye(n)])]
        lb, ub = [beq], [beq]
        blocks.append(self._window_rows(rows, k_s, K))
        lb.append(np.full(rows.size, -band_mm))
        ub.append(np.full(rows.size, band_mm))
        nv = K + n
        if tail_rows is not None:
            # z_e: the state at the window's end, then the free response from it.
            eq_e, beq_e = self._state_rows(K, K)
            tail_rows = np.asarray(tail_rows, int)
            tz = self.r[tail_rows - end] @ self.S_inv
            blocks = [sp.hstack([b, sp.csr_matrix((b.shape[0], n))]) for b in blocks]
            blocks.append(sp.hstack([sp.csr_matrix(eq_e), sp.csr_matrix((n, n)), sp.eye(n)]))
            lb.append(beq_e)
            ub.append(beq_e)
            blocks.append(sp.hstack([sp.csr_matrix((tail_rows.size, K + n)), sp.csr_matrix(tz)]))
            lb.append(np.full(tail_rows.size, -band_mm))
            ub.append(np.full(tail_rows.size, band_mm))
            nv += n
        A = sp.vstack(blocks).tocsr()
        blo = np.concatenate([np.full(K, -self.v_bound), np.full(nv - K, -np.inf)])
        bhi = np.concatenate([np.full(K, self.v_bound), np.full(nv - K, np.inf)])
        res = self._solve(np.zeros(nv), A, np.concatenate(lb), np.concatenate(ub), blo, bhi)
        return res.status, (res.x[:K] * self.v_scale if res.status == 0 else None)

    def relaxed_feasible(self, j: int, band_mm: float, window_samples: int) -> bool:
        """
        Return False to prove that no input keeps |tip| <= band at every sample after j.

        An LP the solvers leave undecided counts as feasible: it proves nothing.
        """
        end = min(j + window_samples, self.n_samples - 1)
        return self._settle_lp(j, end, band_mm)[0] != 2

    def certified_input(self, j: int, band_mm: float, window_samples: int,
                        max_rounds: int = 12) -> np.ndarray | None:
        """
        Held voltages (V) with |tip| < band at every sample after j, verified (None: not found).

        The window (j, end] is solved with free inputs, the input is zero after it and the free
        tail is constrained on a sparse set of rows, grown by the samples a full simulation
        finds outside the band.
        """
        last = self.n_samples - 1
        end = min(-(-(j + window_samples) // self.n_sub) * self.n_sub, self.n_periods * self.n_sub)
        tail = np.arange(end + 1, last + 1, 20) if end < last else None
        band_in = band_mm - _CERT_MARGIN_MM
        for _ in range(max_rounds):
            u = self._settle_lp(j, end, band_in, tail if end < last else None)[1]
            if u is None:
                return None
            tip = np.abs(self.tip_mm(u))
            bad = np.nonzero(tip[j + 1:] >= band_mm)[0] + j + 1
            if bad.size == 0:
                return u
            if tail is None or bad[0] <= end:  # the window's own rows hold by construction
                return None
            # The violating tail samples join the rows (at most about 200 per round).
            tail = np.union1d(tail, bad[::max(1, bad.size // 200)])
        return None


def plant_scales(model: BeamModel) -> tuple[float | None, float | None]:
    """
    Stiffness and damping scales of a model built by ``build_beam_model`` from its config.

    None where the model is not such a scaled beam (or has no damping to scale).
    """
    from .model import build_beam_model

    nominal = build_beam_model(model.config)
    ks = float(np.sum(model.K * nominal.K) / np.sum(nominal.K * nominal.K))
    if not np.allclose(model.K, ks * nominal.K, rtol=1e-12, atol=0.0):
        return None, None
    D1 = model.config.alpha * model.M + model.config.beta * model.K
    if not np.any(D1):
        return ks, None
    ds = float(np.sum(model.D * D1) / np.sum(D1 * D1))
    return ks, (ds if np.allclose(model.D, ds * D1, rtol=1e-12, atol=0.0) else None)


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/smart_beam/limit`` (``~/.cache/smart_beam/limit`` without it)."""
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    return Path(base) / 'smart_beam' / 'limit'


_MEMORY: dict[str, dict] = {}


def _cache_key(model: BeamModel, args: dict) -> str:
    h = hashlib.sha256(_ALGORITHM.encode())
    for a in (model.A, model.B, model.x0, model.tip_row):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    h.update(json.dumps(args, sort_keys=True).encode())
    return h.hexdigest()


def physical_limit(model: BeamModel, *, period=CONTROL_PERIOD_S, voltage_limit=VOLTAGE_LIMIT_V,
                   duration=10.0, plant_step=PLANT_STEP_S, window=(2.4, 2.6), band=2e-4,
                   actuator_gain_scale=1.0, settle_window=0.1, cache_dir=None) -> PhysicalLimit:
    """
    Return the physical limit of the plant ``model`` released from ``model.x0``.

    Parameters
    ----------
    model : BeamModel
        The plant (e.g. ``build_beam_model(cfg, stiffness_scale=.., damping_scale=..)``).
    period : float
        s, the inputs are held every period (zero-order hold).
    voltage_limit : float
        V, ``|u| <= voltage_limit``.
    duration : float
        s, length of the run the settling time refers to.
    plant_step : float
        s, the sample grid (the plant step of the experiment), dividing ``period``.
    window : (float, float)
        s, the window of the peak.
    band : float
        m, the settling band.
    actuator_gain_scale : float
        Factor on the actuator gain B.
    settle_window : float
        s, length W of the rows each relaxed settling LP constrains (module docstring); it
        changes the work and how often the bounds meet, never the validity of either.
    cache_dir : path-like, optional
        Keep results as JSON files there, keyed by a hash of the plant's matrices, its initial
        state and every argument (e.g. :func:`default_cache_dir`). Results are also kept in
        memory for the process, under the same key, whatever this is.

    Returns
    -------
    PhysicalLimit

    """
    args = {'period': period, 'voltage_limit': voltage_limit, 'duration': duration,
            'plant_step': plant_step, 'window': [float(v) for v in window], 'band': band,
            'actuator_gain_scale': actuator_gain_scale, 'settle_window': settle_window}
    for name in ('period', 'voltage_limit', 'duration', 'plant_step', 'band',
                 'actuator_gain_scale', 'settle_window'):
        v = args[name]
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise ValueError(f'{name}: {v!r} is not a number')
        args[name] = float(v)
    key = _cache_key(model, args)
    path = None if cache_dir is None else Path(cache_dir) / f'limit-{key[:32]}.json'
    stored = _MEMORY.get(key)
    if stored is None and path is not None and path.is_file():
        try:
            stored = json.loads(path.read_text())
        except (OSError, ValueError):
            stored = None  # an unreadable entry is solved again and rewritten
    if stored is None:
        stored = _solve_limit(model, **args)
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f'.{os.getpid()}.tmp')
            tmp.write_text(json.dumps(stored))
            os.replace(tmp, path)
    _MEMORY[key] = stored
    return PhysicalLimit(stored['min_tip_peak_2p4_2p6_mm'], stored['min_settling_time_0p2mm_s'],
                         json.loads(json.dumps(stored['inputs'])))


def _solve_limit(model, *, period, voltage_limit, duration, plant_step, window, band,
                 actuator_gain_scale, settle_window) -> dict:
    lo, hi = window
    _check('band', band, band > 0 and math.isfinite(band), '> 0 m')
    _check('settle_window', settle_window, settle_window > 0 and math.isfinite(settle_window),
           '> 0 s')
    if not lo < hi:
        raise ValueError(f'window: {window!r}; allowed lo < hi')
    t0 = time.perf_counter()
    prob = LimitProblem(model, period=period, plant_step=plant_step, duration=duration,
                        voltage_limit=voltage_limit, actuator_gain_scale=actuator_gain_scale)
    peak, _ = prob.min_peak(lo, hi)
    band_mm = band * _MM
    w = max(1, round(settle_window / prob.plant_step))
    last = prob.n_samples - 1
    # Invariant: relaxed(lo_j) infeasible (or lo_j = -1), relaxed(hi_j) feasible (hi_j = last:
    # nothing left to constrain). The full problem's feasibility is monotone in j, so every
    # j <= lo_j is infeasible for it too.
    lo_j, hi_j = -1, last
    while hi_j - lo_j > 1:
        mid = (lo_j + hi_j) // 2
        if prob.relaxed_feasible(mid, band_mm, w):
            hi_j = mid
        else:
            lo_j = mid
    settling = upper = None
    if hi_j < last:
        settling = float(prob.t[hi_j])
        if prob.certified_input(hi_j, band_mm, w) is not None:
            upper = settling
        else:
            # Bracket from above with certified inputs (a valid upper bound, maybe not tight).
            a, b = hi_j, last
            while b - a > 1:
                mid = (a + b) // 2
                if prob.certified_input(mid, band_mm, w) is not None:
                    b = mid
                else:
                    a = mid
            upper = float(prob.t[b]) if b < last else None
    ks, ds = plant_scales(model)
    inputs = {
        'stiffness_scale': ks,
        'damping_scale': ds,
        'actuator_gain_scale': actuator_gain_scale,
        'voltage_limit_V': voltage_limit,
        'period_s': period,
        'plant_step_s': plant_step,
        'duration_s': duration,
        'window_s': [lo, hi],
        'band_m': band,
        'initial_tip_m': float(model.tip_row @ model.x0),
        'settle_window_s': w * prob.plant_step,
        'settling_resolution_s': prob.plant_step,
        'settling_exact': settling is not None and upper == settling,
        'settling_upper_bound_s': upper,
        'lp_count': prob.lp_count,
        'solve_time_s': time.perf_counter() - t0,
    }
    # Below HiGHS's feasibility tolerance (1e-7 mm in these rows) a peak is zero.
    peak = 0.0 if peak < _LP_TOLERANCE_MM else peak
    return {'min_tip_peak_2p4_2p6_mm': peak, 'min_settling_time_0p2mm_s': settling,
            'inputs': inputs}


def _number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f'{text!r}; allowed a finite number')
    return v


def format_limit(result: PhysicalLimit) -> str:
    """Return the limit as a few lines of text."""
    i = result.inputs
    scale = ', '.join(f'{name} x{"?" if i[key] is None else f"{i[key]:g}"}' for name, key in (
        ('stiffness', 'stiffness_scale'), ('damping', 'damping_scale'),
        ('actuator gain', 'actuator_gain_scale')))
    lines = [f'physical limit: {scale}; |u| <= {i["voltage_limit_V"]:g} V held every '
             f'{i["period_s"] * 1e3:g} ms, release from {i["initial_tip_m"] * 1e3:g} mm, '
             f'{i["duration_s"]:g} s run']
    lo, hi = i['window_s']
    lines.append(f'  smallest peak |tip| over {lo:g}-{hi:g} s   '
                 f'{result.min_tip_peak_2p4_2p6_mm:.4g} mm')
    band = i['band_m'] * 1e3
    res = i['settling_resolution_s']
    if result.min_settling_time_0p2mm_s is None:
        lines.append(f'  earliest settling to {band:g} mm       none: no input settles within '
                     f'{i["duration_s"]:g} s')
    else:
        if i['settling_exact']:
            how = f'exact on the {res * 1e3:g} ms grid'
        elif i['settling_upper_bound_s'] is None:
            how = 'a lower bound; no settling input certified'
        else:
            how = f'a lower bound; an input settling by {i["settling_upper_bound_s"]:.4f} s exists'
        lines.append(f'  earliest settling to {band:g} mm       '
                     f'{result.min_settling_time_0p2mm_s:.4f} s ({how})')
    lines.append(f'  {i["lp_count"]} LPs, {i["solve_time_s"]:.2f} s')
    return '\n'.join(lines)


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``smart-beam limit`` and its options; return its parser."""
    parser = subparsers.add_parser(
        'limit', description='The best any input held every period with |u| <= the voltage '
                             'limit could do on the plant, with perfect knowledge.')

    def one_line_error(message):
        # A usage error is one line on stderr, exit status 2, as a bad value found later is.
        parser.exit(2, f'{parser.prog}: error: {message}\n')

    parser.error = one_line_error
    parser.add_argument('--beam', help='beam model YAML (default: config/beam.yaml)')
    parser.add_argument('--stiffness-scale', type=_number, default=1.0,
                        help='factor on K (default 1)')
    parser.add_argument('--damping-scale', type=_number, default=1.0,
                        help='factor on D (default 1)')
    parser.add_argument('--actuator-gain-scale', type=_number, default=1.0,
                        help='factor on the actuator gain B (default 1)')
    parser.add_argument('--duration', type=_number, default=10.0,
                        help='run length, s (default 10)')
    parser.add_argument('--voltage-limit', type=_number, default=VOLTAGE_LIMIT_V,
                        help=f'V (default {VOLTAGE_LIMIT_V:g})')
    parser.add_argument('--period', type=_number, default=CONTROL_PERIOD_S,
                        help=f'hold period, s (default {CONTROL_PERIOD_S:g})')
    parser.add_argument('--no-cache', action='store_true',
                        help=f'solve again, do not read or write {default_cache_dir()}')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    return parser


def main(argv=None) -> int:
    """``smart-beam limit`` on ``argv``; a usage error returns 2 (``--help`` 0), not raises."""
    from .cli_args import command_main

    try:
        return command_main(add_parser, run, argv)
    except SystemExit as exc:
        return exc.code


def run(args) -> int:
    """``smart-beam limit``: the physical limit of one plant (``--json`` for one object)."""
    from .config import ConfigError, default_config_path, load_model_config
    from .model import build_beam_model

    try:
        cfg = load_model_config(args.beam or default_config_path('beam.yaml'))
        model = build_beam_model(cfg, stiffness_scale=args.stiffness_scale,
                                 damping_scale=args.damping_scale)
        result = physical_limit(model, period=args.period, voltage_limit=args.voltage_limit,
                                duration=args.duration,
                                actuator_gain_scale=args.actuator_gain_scale,
                                cache_dir=None if args.no_cache else default_cache_dir())
    except (ConfigError, ValueError) as exc:
        print(f'smart-beam limit: error: {exc}', file=sys.stderr)
        return 2
    print(json.dumps(result.to_json()) if args.json else format_limit(result))
    return 0
