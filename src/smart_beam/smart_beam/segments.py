"""
The files of a run, segment by segment, and the end-of-run protocol that closes them.

A :class:`Segment` is one run (one plant start): its CSV (:mod:`.run_csv`), bag
(:mod:`.bag_writer`) and gap counter. It closes once the plant's ``end`` event and every
message the end announced (:func:`expected_counts`) are in and :data:`RUN_END_IDLE_S`
passed, or after :data:`RUN_END_GIVE_UP_S` without a message.
:func:`preserve_interrupted_run` moves the segments of a logger that was killed aside and
makes their files readable.
"""
from __future__ import annotations

import json
import pathlib
import shutil
from typing import Dict, List, Optional, Sequence, Tuple

from .bag_writer import bag_is_closed, BagWriter, recover_bag, RUN_EVENT_TYPE
from .interfaces import (ACTUATOR_VOLTAGE, APPLIED_VOLTAGE, BEAM_SAMPLES, RUN_EVENT,
                         RUN_EVENT_END, RUN_EVENT_RELEASE, SLIDING_VARIABLE, TIP_DISPLACEMENT)
from .run_csv import CsvLog, read_csv
from .run_summary import summarize_log, write_summary
from .sample_timing import GapCounter

#: After the plant said ``end``: the run is closed once every message it announced is in
#: and none came for this long (wall s) ...
RUN_END_IDLE_S = 0.1
#: ... or, when some never come, after this long without a message: far longer than the
#: heartbeat period (0.1 s in the suite's profiles, 3 s Fast DDS's default) after which a
#: reliable writer resends what a reader missed.
RUN_END_GIVE_UP_S = 5.0


class Segment:
    """
    The files of one run (one plant start): CSV, bag and gap counter.

    Parameters
    ----------
    directory : pathlib.Path
        Where ``log.csv``, ``bag/`` and ``summary.json`` go (created if missing).
    topics : sequence of (str, str)
        Topic names and their ROS types, registered in the bag.
    plant_step_s : float
        Expected sim time between tip samples, s (a longer step is a gap).
    bag_split_s : float
        Sim time per bag file, s; 0 = one file.

    """

    def __init__(self, directory: pathlib.Path, topics: Sequence[Tuple[str, str]],
                 plant_step_s: float, bag_split_s: float = 0.0) -> None:
        self.dir = directory
        self.dir.mkdir(parents=True, exist_ok=True)
        self.csv = CsvLog(self.dir / 'log.csv')
        self.bag = BagWriter(self.dir / 'bag', split_duration_s=bag_split_s)
        for topic, msg_type in topics:
            self.bag.add_topic(topic, msg_type)
        self.gaps = GapCounter(plant_step_s)
        self.counts = {t: 0 for t, _ in topics}
        self.first_tip_ns = None  # sim ns: 0 when the logger saw the run start
        self.next_ns = {}         # per Float64 topic: stamp of its next message, sim ns
        self.closed = False
        self.end_s: Optional[float] = None  # sim time of the plant's ``end``, s
        self.expected: Dict[str, int] = {}  # what the end announced, by topic
        self.releases: List[float] = []     # sim times of the releases again, s
        self.realtime: Optional[dict] = None  # how the plant kept real time (its ``end``)

    def missing(self) -> Dict[str, int]:
        """Messages the ``end`` announced that are not in yet, by topic (empty: none)."""
        return {t: n - self.counts.get(t, 0) for t, n in self.expected.items()
                if self.counts.get(t, 0) < n}

    def record_event(self, topic: str, name: str, t_s: float, wall_s: float, cdr: bytes,
                     expected: Optional[Dict[str, int]] = None) -> None:
        """
        Log the run event ``name`` (``release``, ``end``) of sim time ``t_s`` on ``topic``.

        One CSV row (``value`` = the name) and one bag message (log time = ``t_s``); the
        bag gets the topic at its first event, so a run without events has none. For an
        ``end``, ``expected`` is what the run must hold by topic (:func:`expected_counts`).
        """
        self.csv.write_event(t_s, wall_s, RUN_EVENT, name)
        if topic not in self.counts:
            self.bag.add_topic(topic, RUN_EVENT_TYPE)
            self.counts[topic] = 0
        self.bag.write(topic, cdr, int(round(t_s * 1e9)))
        self.counts[topic] += 1
        if name == RUN_EVENT_END:
            self.end_s = t_s
            self.expected = dict(expected or {})
        elif name == RUN_EVENT_RELEASE:
            self.releases.append(t_s)

    def end_reached(self, idle_s: float) -> Optional[str]:
        """
        Say whether a run that ended may close, ``idle_s`` wall s after its last message.

        Returns ``'complete'`` once the tips reach the end's sim time, every topic holds
        what the end announced (:attr:`expected`) and :data:`RUN_END_IDLE_S` passed
        without a message; ``'incomplete'`` when not after :data:`RUN_END_GIVE_UP_S`; else
        None (wait; also before any ``end``, or once closed).
        """
        if self.end_s is None or self.closed:
            return None
        # Tip stamps are whole ns and the end's time a float sum of steps: 1 us is far
        # below a plant step and far above their difference.
        complete = (self.gaps.last is not None and self.gaps.last >= self.end_s - 1e-6
                    and not self.missing())
        if complete and idle_s >= RUN_END_IDLE_S:
            return 'complete'
        if idle_s >= RUN_END_GIVE_UP_S:
            return 'incomplete'
        return None

    def add_topic(self, topic: str, msg_type: str) -> None:
        """Register ``topic`` in the bag if it is not yet (a topic that may stay silent)."""
        if topic not in self.counts:
            self.bag.add_topic(topic, msg_type)
            self.counts[topic] = 0

    def flush(self) -> None:
        """Hand the buffered rows and messages to the OS."""
        self.csv.flush()
        self.bag.flush()

    def close(self) -> None:
        """Close the CSV and the bag; idempotent."""
        if not self.closed:
            self.csv.close()
            self.bag.close()
            self.closed = True

    def close_and_summarize(self, voltage_limit_V: float, extra: Dict[str, object]) -> dict:
        """Close the files and write ``summary.json``: :func:`summarize_log` plus ``extra``."""
        self.close()
        summary = summarize_log(self.dir, voltage_limit_V)
        summary.update({
            'gaps': self.gaps.gaps,
            'missing_samples': self.gaps.missing,
            # What the plant's end announced and never came, by topic ({} = all in).
            'missing_at_end': {t.rsplit('/', 1)[-1]: n for t, n in self.missing().items()},
            'expected_step_s': self.gaps.step,
            'bag_messages': self.bag.count,
            'csv_rows': self.csv.rows,
        })
        if self.realtime is not None:
            summary['realtime'] = self.realtime
        summary.update(extra)
        write_summary(self.dir / 'summary.json', summary)
        return summary


def expected_counts(event: dict, topic_of: Dict[str, str]) -> Dict[str, int]:
    """
    Return what the log of a run must hold once the plant said ``end``, by (full) topic name.

    Parameters
    ----------
    event : dict
        The ``end`` (:func:`smart_beam.interfaces.parse_run_event`): its ``messages`` are
        what the plant published by topic (``beam_samples``, every plant step, and with an
        excitation the applied voltages are what the logger records of them) and the
        commands it took.
    topic_of : dict
        Full topic name of each relative one the logger records.

    Returns
    -------
    dict
        Those counts; the commands, and as many sliding variables (the controller sends one
        with each), plus one when ``answer_pending`` (its answer to the last sample).

    """
    messages = event.get('messages') or {}
    out = {topic_of[k]: int(messages[k])
           for k in (BEAM_SAMPLES, APPLIED_VOLTAGE)
           if k in messages and k in topic_of}
    if ACTUATOR_VOLTAGE in messages:
        answers = int(messages[ACTUATOR_VOLTAGE]) + (1 if event.get('answer_pending') else 0)
        for k in (ACTUATOR_VOLTAGE, SLIDING_VARIABLE):
            if k in topic_of:
                out[topic_of[k]] = answers
    return out


def _segment_dirs(directory: pathlib.Path):
    """Return the run in ``directory``: itself, then ``segment_1``, ``segment_2``, ..."""
    extra = [d for d in directory.glob('segment_*') if d.name[8:].isdigit()]
    return [directory] + sorted(extra, key=lambda d: int(d.name[8:]))


def preserve_interrupted_run(out: pathlib.Path, voltage_limit_V: float) -> Optional[dict]:
    """
    Move a run whose logger was killed out of ``out`` and make its files readable.

    Parameters
    ----------
    out : pathlib.Path
        The logger's output directory, possibly holding an earlier run.
    voltage_limit_V : float
        Actuator limit, V, for the recovered summary.

    Returns
    -------
    dict or None
        None when ``out`` holds no run or one that was closed cleanly (it is replaced:
        its extra segment directories are removed so that runs never mix). Otherwise
        ``directory`` (where the run now is), ``csv_rows`` and ``bag_messages`` (what was
        recovered, over all its segments) and ``last_tip_stamp_s`` (sim time, s, of the
        last tip sample kept; rows after the last flush before the kill are lost).

    """
    segs = [d for d in _segment_dirs(out) if (d / 'log.csv').exists()]
    if not segs:
        return None
    if all((d / 'summary.json').exists() and bag_is_closed(d / 'bag') for d in segs):
        for d in segs[1:]:
            shutil.rmtree(d)
        return None
    n = 1
    while (out / f'interrupted_{n}').exists():
        n += 1
    dest = out / f'interrupted_{n}'
    dest.mkdir()
    for d in segs[1:]:
        shutil.move(str(d), str(dest / d.name))
    for name in ('log.csv', 'bag', 'summary.json', 'tip.png', 'voltage.png', 'sliding.png'):
        if (out / name).exists():
            shutil.move(str(out / name), str(dest / name))
    report = {'directory': str(dest), 'csv_rows': 0, 'bag_messages': 0,
              'last_tip_stamp_s': None}
    for d in _segment_dirs(dest):
        if not (d / 'log.csv').exists():
            continue
        bag = None
        if (d / 'bag').is_dir() and not bag_is_closed(d / 'bag'):
            try:
                bag = recover_bag(d / 'bag')
            except (OSError, ValueError) as exc:
                bag = {'error': str(exc), 'messages': 0}
        summary_path = d / 'summary.json'
        if summary_path.exists():
            summary = json.loads(summary_path.read_text())
        else:
            summary = summarize_log(d, voltage_limit_V)
            summary['csv_rows'] = sum(summary['samples'].values())
            summary['recovered_after_kill'] = True
        if bag is not None:
            summary['bag_messages'] = bag['messages']
            summary['bag_recovery'] = bag
        write_summary(summary_path, summary)
        report['csv_rows'] += int(summary.get('csv_rows', 0))
        report['bag_messages'] += int(summary.get('bag_messages', 0))
        tip = read_csv(d / 'log.csv').get(TIP_DISPLACEMENT)
        if tip and tip['t']:
            report['last_tip_stamp_s'] = tip['t'][-1]
    return report
