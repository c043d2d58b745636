"""Bringup: ``smart-beam run`` starts plant, controller and logger, runs the release, stops.

The three nodes run as separate processes on one ROS domain (``--domain-id``, else
``$ROS_DOMAIN_ID``, else a free one leased for the run). The plant waits until its peers
are matched, releases the beam from the configured tip deflection, runs ``--duration``
seconds of sim time and exits; then the controller and the logger are stopped with SIGINT
(the logger drains its queues, closes the CSV and the bag and writes the summary and the
figures). The summary printed (or ``--json``) is computed from the logged data.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import signal
import sys
import time
from typing import List, Optional

from .supervisor import Supervisor, allocate_domain_id

SUMMARY_KEYS = ('tip_peak_2p4_2p6_mm', 'settling_time_0p2mm_s', 'u_rms_4_5_V',
                'saturation_fraction')


def default_params_file() -> pathlib.Path:
    """The ROS parameter file: the workspace's ``config/smart_beam.yaml``, else share/."""
    try:
        from smart_beam_core.config import default_config_dir
        candidate = pathlib.Path(default_config_dir()) / 'smart_beam.yaml'
        if candidate.is_file():
            return candidate
    except Exception:  # noqa: BLE001 - fall back to the installed copy
        pass
    from ament_index_python.packages import get_package_share_directory
    return pathlib.Path(get_package_share_directory('smart_beam')) / 'config' / 'smart_beam.yaml'


def build_parser() -> argparse.ArgumentParser:
    """The options of ``smart-beam run``."""
    ap = argparse.ArgumentParser(
        prog='smart-beam run',
        description='Run the 15 mm release over ROS 2: plant, controller and logger as '
                    'separate processes; print the summary of the logged data.')
    ap.add_argument('--mode', choices=('realtime', 'lockstep'), default='realtime',
                    help='realtime: sim time paced to wall time; lockstep: the plant waits '
                         'for each command (deterministic). Default: realtime')
    ap.add_argument('--duration', type=float, default=5.0,
                    help='sim time to run, s (default 5)')
    ap.add_argument('--feedback', choices=('observer', 'state'), default=None,
                    help='controller feedback (default: as in config/controller.yaml)')
    ap.add_argument('--open-loop', action='store_true',
                    help='run the plant and the logger only (0 V)')
    ap.add_argument('--domain-id', type=int, default=None,
                    help='ROS domain id, 0-101 (default: $ROS_DOMAIN_ID, else a free one)')
    ap.add_argument('--out', default=None,
                    help='output directory (default: out/ros_<mode>_<closed|open>)')
    ap.add_argument('--json', action='store_true', help='print the summary as JSON')
    return ap


def _default_feedback() -> str:
    from smart_beam_core.config import default_config_path, load_controller_config
    return load_controller_config(default_config_path('controller.yaml')).feedback


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    """Run one experiment as parsed by :func:`build_parser`; return the exit status."""
    if not (args.duration > 0):
        print(f'smart-beam run: --duration {args.duration}: must be > 0', file=sys.stderr)
        return 2
    preferred = args.domain_id
    if preferred is None and os.environ.get('ROS_DOMAIN_ID', '').strip():
        try:
            preferred = int(os.environ['ROS_DOMAIN_ID'])
        except ValueError:
            print(f"smart-beam run: ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']!r} is not an "
                  'integer', file=sys.stderr)
            return 2
    feedback = args.feedback or _default_feedback()
    loop = 'open' if args.open_loop else 'closed'
    out = pathlib.Path(args.out or f'out/ros_{args.mode}_{loop}').resolve()
    out.mkdir(parents=True, exist_ok=True)
    for stale in ('summary.json',):
        (out / stale).unlink(missing_ok=True)
    try:
        lease = allocate_domain_id(preferred)
    except (ValueError, RuntimeError) as exc:
        print(f'smart-beam run: {exc}', file=sys.stderr)
        return 2

    t_wall = time.monotonic()
    status = 0
    # SIGTERM (a CI timeout, a container stop) must stop the nodes like Ctrl-C does.
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    with lease, Supervisor(lease.domain_id, out / 'logs', str(default_params_file())) as sup:
        say = (lambda *a: print(*a, file=sys.stderr)) if args.json else print
        say(f'smart-beam run: {args.mode}, {loop} loop, '
            f'{"no" if args.open_loop else feedback} feedback, '
            f'{args.duration} s, ROS domain {lease.domain_id}, output {out}')
        sup.start('logger', {'output_dir': str(out), 'mode': args.mode})
        if not args.open_loop:
            sup.start('controller', {'mode': args.mode, 'feedback': feedback})
        plant = sup.start('plant', {'mode': args.mode, 'duration': args.duration,
                                    'publish_state': feedback == 'state' and not args.open_loop,
                                    'wait_for_controller': not args.open_loop})
        # Generous: the plant gives up by itself after its start_timeout (60 s).
        budget = 90.0 + (3.0 * args.duration if args.mode == 'realtime' else 60.0 * args.duration)
        deadline = time.monotonic() + budget
        try:
            while plant.running() and time.monotonic() < deadline:
                failed = {n: c for n, c in sup.failed().items() if n != 'plant'}
                if failed:
                    break
                time.sleep(0.1)
        except KeyboardInterrupt:
            say('smart-beam run: interrupted; stopping the nodes')
            status = 130
        early = {n: c for n, c in sup.failed().items() if n != 'plant'}
        if plant.running() and status == 0:
            if early:
                say(f'smart-beam run: {", ".join(early)} failed before the plant finished')
            else:
                say(f'smart-beam run: the plant did not finish within {budget:.0f} s')
            status = 1
        codes = {}
        for name in ('plant', 'controller', 'logger'):
            if name in sup.procs:
                codes[name] = sup.stop(name, timeout=90.0 if name == 'logger' else 10.0)
        for name, code in codes.items():
            if code != 0:
                say(f'smart-beam run: {name} exited with status {code}; its log: '
                    f'{sup.procs[name].log_path}')
                tail = sup.procs[name].output().strip().splitlines()[-3:]
                for line in tail:
                    say(f'    {line}')
                status = status or 1

    signal.signal(signal.SIGTERM, previous)
    summary_path = out / 'summary.json'
    if not summary_path.exists():
        print(f'smart-beam run: no summary written ({summary_path})', file=sys.stderr)
        return status or 1
    summary = json.loads(summary_path.read_text())
    summary.update({'mode': args.mode, 'feedback': None if args.open_loop else feedback,
                    'open_loop': args.open_loop, 'domain_id': lease.domain_id,
                    'out': str(out), 'wall_time_s': round(time.monotonic() - t_wall, 3),
                    'exit_codes': codes})
    if args.json:
        print(json.dumps(summary, indent=2, sort_keys=True))
    else:
        print_summary(summary)
    return status


def _fmt(value, unit: str, digits: int = 3, general: bool = False) -> str:
    if value is None:
        return 'n/a (the run does not cover the window)'
    return f'{value:.{digits}g} {unit}' if general else f'{value:.{digits}f} {unit}'


def print_summary(summary: dict) -> None:
    """Print the human-readable summary of a run."""
    print(f"tip peak 2.4-2.6 s : {_fmt(summary.get('tip_peak_2p4_2p6_mm'), 'mm')}")
    settling = summary.get('settling_time_0p2mm_s')
    if settling is None and summary.get('duration_s') is not None:
        settling_text = f"> {summary['duration_s']:.3g} s (above 0.2 mm at the end of the run)"
    else:
        settling_text = _fmt(settling, 's')
    print(f'settling to 0.2 mm : {settling_text}')
    print(f"rms voltage 4-5 s  : {_fmt(summary.get('u_rms_4_5_V'), 'V', general=True)}")
    print(f"saturation fraction: {_fmt(summary.get('saturation_fraction'), '', 3)}")
    print(f"tip samples        : {summary.get('samples', {}).get('tip_displacement', 0)}, "
          f"gaps {summary.get('gaps')}, missing {summary.get('missing_samples')}")
    out = summary.get('out')
    print(f'logs and figures   : {out}/log.csv, {out}/bag/, {out}/tip.png, '
          f'{out}/voltage.png, {out}/sliding.png')


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point of ``smart-beam run``; ``argv`` excludes the program name."""
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    return run(args)


def console_main() -> None:
    """Console script ``bringup`` (``ros2 run smart_beam bringup``)."""
    sys.exit(main())


if __name__ == '__main__':
    console_main()
