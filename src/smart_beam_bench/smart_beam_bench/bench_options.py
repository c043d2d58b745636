"""The options every benchmark's main takes: where it runs, where it writes, how it prints."""
from __future__ import annotations

import argparse


def add_run_options(parser: argparse.ArgumentParser, default_out: str) -> None:
    """
    Add ``--domain-id``, ``--out`` and ``--json`` to a benchmark's ``parser``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The benchmark's parser.
    default_out : str
        Its output directory when ``--out`` is not given (``out/<benchmark>``).

    """
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS domain id (default: a free one, leased for the run)')
    parser.add_argument('--out', default=default_out,
                        help=f'output directory (default {default_out})')
    parser.add_argument('--json', action='store_true', help='also print the raw results as JSON')
