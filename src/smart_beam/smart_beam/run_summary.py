"""
What a run's files say: the summary of a segment's CSV (``summary.json``) and its figures.

The summary holds :func:`smart_beam_core.experiment.summarize`'s figures of merit, the
settling time of every release and the sample counts; the figures are ``tip.png``,
``voltage.png`` and ``sliding.png``.
"""
from __future__ import annotations

import json
import os
import pathlib

from .interfaces import (ACTUATOR_VOLTAGE, APPLIED_VOLTAGE, RUN_EVENT, RUN_EVENT_END,
                         RUN_EVENT_RELEASE, SENSOR_VOLTAGE, SLIDING_VARIABLE, TIP_DISPLACEMENT)
from .run_csv import read_csv


def summarize_log(directory, voltage_limit_V: float) -> dict:
    """
    Summarise the CSV of a segment with :func:`smart_beam_core.experiment.summarize`.

    Parameters
    ----------
    directory : path-like
        Segment directory holding ``log.csv``.
    voltage_limit_V : float
        Actuator limit, V.

    Returns
    -------
    dict
        The core's summary keys plus per-topic sample counts (``samples``); ``releases``,
        one entry per release of the run, the one at t = 0 first, with its sim time
        ``t_s`` and ``settling_time_0p2mm_s`` counted from it (None: it did not settle
        before the next release or the end, or the log does not show it from its start;
        :func:`smart_beam_core.experiment.release_settling_times`); ``run_end_s``, the sim
        time of the plant's ``end`` (None: the log ends without it).

    """
    import numpy as np
    from smart_beam_core.experiment import summarize, summarize_releases

    data = read_csv(pathlib.Path(directory) / 'log.csv')
    empty = {'t': [], 'value': []}
    tip = data.get(TIP_DISPLACEMENT, empty)
    # With the plant's excitation the beam got the applied voltage, not the command.
    u = data.get(APPLIED_VOLTAGE) or data.get(ACTUATOR_VOLTAGE, empty)
    s = data.get(SLIDING_VARIABLE, empty)
    t_tip = np.asarray(tip['t'], dtype=float)
    out = {'samples': {k: len(v['t']) for k, v in data.items()}}
    events = data.get(RUN_EVENT, {'t': [], 'value': []})
    released = [t for t, name in zip(events['t'], events['value']) if name == RUN_EVENT_RELEASE]
    ends = [t for t, name in zip(events['t'], events['value']) if name == RUN_EVENT_END]
    out['run_end_s'] = ends[-1] if ends else None
    out['releases'] = summarize_releases(t_tip, np.asarray(tip['value'], dtype=float),
                                         [0.0] + sorted(released))
    if t_tip.size:
        t_u = np.asarray(u['t'], dtype=float)
        u_v = np.asarray(u['value'], dtype=float)
        if not t_u.size:  # open loop without excitation: the plant held 0 V throughout
            t_u, u_v = t_tip, np.zeros_like(t_tip)
        s_v = np.asarray(s['value'], dtype=float) if s['t'] else None
        summary = summarize(t_tip, np.asarray(tip['value'], dtype=float), t_u, u_v, s_v,
                            voltage_limit=voltage_limit_V)
        out.update({k: (float(v) if isinstance(v, (int, float, np.floating)) else v)
                    for k, v in summary.items()})
    return out


def write_summary(path: pathlib.Path, summary: dict) -> None:
    """Write a summary as sorted, indented JSON (atomically: a reader never sees half of it)."""
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_text(json.dumps(summary, indent=2, sort_keys=True) + '\n')
    os.replace(tmp, path)


def preload_figure_modules() -> None:
    """Import what :func:`write_figures` and the summary need (0.5-1 s): then they only work."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot  # noqa: F401
    import smart_beam_core.experiment  # noqa: F401


#: Most points drawn per series: a figure is 770 px wide, so more change nothing seen.
FIGURE_POINTS = 4000


def write_figures(directory) -> None:
    """Write ``tip.png``, ``voltage.png`` and ``sliding.png`` of a segment's CSV."""
    preload_figure_modules()
    from matplotlib.figure import Figure

    directory = pathlib.Path(directory)
    data = read_csv(directory / 'log.csv')
    panels = [
        ('tip.png', [(TIP_DISPLACEMENT, 1e3, 'tip deflection')], 'tip deflection, mm'),
        ('voltage.png', [(ACTUATOR_VOLTAGE, 1.0, 'actuator'), (SENSOR_VOLTAGE, 1.0, 'sensor')],
         'voltage, V'),
        ('sliding.png', [(SLIDING_VARIABLE, 1.0, 's')], 'sliding variable s'),
    ]
    for name, series, ylabel in panels:
        fig = Figure(figsize=(7, 3.2), dpi=110)
        ax = fig.add_subplot()
        for key, scale, label in series:
            if key in data:
                every = -(-len(data[key]['t']) // FIGURE_POINTS)  # ceil
                ax.plot(data[key]['t'][::every], [v * scale for v in data[key]['value'][::every]],
                        lw=0.7, label=label)
        ax.set_xlabel('sim time, s')
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if len(series) > 1:
            ax.legend(loc='upper right')
        # A fixed layout: tight_layout took a third of the drawing time.
        fig.subplots_adjust(left=0.11, right=0.98, bottom=0.15, top=0.96)
        fig.savefig(directory / name)
