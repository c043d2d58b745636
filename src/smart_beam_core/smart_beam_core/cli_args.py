"""Command-line argument types shared by the ``smart-beam`` subcommands."""

import argparse
import math


def number_argument(unit_name: str = '', unit: str = '', zero_allowed: bool = False):
    """
    Return an argparse ``type`` for a finite number above 0 (or at least 0).

    ``unit_name`` ('seconds') and ``unit`` ('s') only shape the one-line error.
    """
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            of = f' of {unit_name}' if unit_name else ''
            raise argparse.ArgumentTypeError(f'{text!r} is not a number{of}') from None
        if not (math.isfinite(v) and (v >= 0 if zero_allowed else v > 0)):
            raise argparse.ArgumentTypeError(
                f'{text!r}{" " + unit if unit else ""}; allowed {">=" if zero_allowed else ">"} 0')
        return v
    return parse
