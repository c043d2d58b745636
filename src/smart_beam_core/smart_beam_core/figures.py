"""Figures like the paper's Figs. 2-11 (PNG, matplotlib's Agg backend, no display needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def bode_full_vs_reduced(model, reduced, path: str | Path, extra=()) -> Path:
    """Fig. 2: magnitude and phase of the full and the reduced model(s), sensor V per actuator V.

    ``extra`` holds further reduced models (e.g. the observer's) to draw beside them.
    """
    plt = _pyplot()
    # Lightly damped peaks are ~1 rad/s wide: sample densely around every resonance.
    wn = 2 * np.pi * model.natural_frequencies_hz()
    around = (wn[:, None] * (1 + np.linspace(-0.03, 0.03, 121))[None, :]).ravel()
    w = np.unique(np.concatenate([np.logspace(1, 5, 800), around[(around > 10) & (around < 1e5)]]))

    def response(A, B, C):
        # (jwI - A)^-1 B for each w via one eigen-decomposition keeps this cheap.
        lam, V = np.linalg.eig(A)
        b = np.linalg.solve(V, B).ravel()
        c = (C @ V).ravel()
        return np.array([np.sum(c * b / (1j * wi - lam)) for wi in w])

    curves = [(response(model.A, model.B, model.C), f"full ({model.n_states} states)")]
    for r in (reduced, *extra):
        curves.append((response(r.A, r.B, r.C), f"balanced, {r.order} states"))
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    for g, label in curves:
        ax1.semilogx(w, 20 * np.log10(np.abs(g)), label=label)
        ax2.semilogx(w, np.degrees(np.unwrap(np.angle(g))), label=label)
    ax1.set_ylabel("magnitude, dB (V/V)")
    ax2.set_ylabel("phase, deg")
    ax2.set_xlabel("frequency, rad/s")
    ax1.legend()
    ax1.grid(True, which="both", alpha=0.3)
    ax2.grid(True, which="both", alpha=0.3)
    fig.suptitle("Bode plot: full vs balanced reduced model")
    return _save(fig, path)


def time_series(t, series: dict, ylabel: str, title: str, path: str | Path, scale: float = 1.0) -> Path:
    """One plot of several time series (``{label: values}``) against t in s."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4))
    for label, values in series.items():
        ax.plot(t, np.asarray(values) * scale, label=label, linewidth=0.8)
    ax.set_xlabel("time, s")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    if len(series) > 1:
        ax.legend()
    return _save(fig, path)


def experiment_figures(closed, open_, out_dir: str | Path, tag: str = "") -> list[Path]:
    """Tip (open vs closed), control voltage and sliding variable of a run.

    ``closed`` and ``open_`` are objects with ``t``, ``tip``, ``actuator_voltage`` and
    ``sliding_variable`` arrays; either may be None.
    """
    out = Path(out_dir)
    paths = []
    tips = {}
    if open_ is not None:
        tips["open loop"] = (open_.t, open_.tip)
    if closed is not None:
        tips["closed loop (SMC)"] = (closed.t, closed.tip)
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4))
    for label, (t, tip) in tips.items():
        ax.plot(t, np.asarray(tip) * 1e3, label=label, linewidth=0.8)
    ax.set_xlabel("time, s")
    ax.set_ylabel("tip displacement, mm")
    ax.set_title("Tip displacement, open vs closed loop")
    ax.grid(True, alpha=0.3)
    ax.legend()
    paths.append(_save(fig, out / f"tip{tag}.png"))
    if closed is not None:
        paths.append(time_series(closed.t, {"u": closed.actuator_voltage}, "actuator voltage, V",
                                 "Control input voltage to the piezo", out / f"voltage{tag}.png"))
        paths.append(time_series(closed.t, {"s": closed.sliding_variable}, "s",
                                 "Sliding variable", out / f"sliding_variable{tag}.png"))
    return paths


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path
