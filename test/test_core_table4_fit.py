"""G refitted on this model to Table 4's closed-loop eigenvalues (issue 7, item 6)."""

import json
import subprocess
import sys

import numpy as np
import pytest
from smart_beam_core import paper
from smart_beam_core.table4_fit import fit_g_to_table4, half_unit_of_last_digit


@pytest.fixture(scope='module')
def fit(model):
    return fit_g_to_table4(model)


def test_half_unit_of_the_fifth_digit():
    assert half_unit_of_last_digit(-3.3486) == pytest.approx(5e-5)
    assert half_unit_of_last_digit(-85330.0) == pytest.approx(0.5)
    assert half_unit_of_last_digit(1148.7) == pytest.approx(0.05)


def test_refit_reproduces_rc_to_1e_4(fit):
    assert abs(fit.RC - paper.PAPER_RC) / paper.PAPER_RC < 1e-4
    # The printed G on this realisation: 2e-3 low, the 1148 rad/s pair's real part 131
    # half-digits away from the printed -3.3486.
    assert abs(fit.RC_start - paper.PAPER_RC) / paper.PAPER_RC > 1e-3
    assert np.max(np.abs(fit.residuals_start)) > 100


def test_every_printed_part_rounds_to_the_table(fit):
    # |r| < 1 half unit of the last printed digit: the computed part rounds to the printed one.
    assert fit.residuals.size == 23  # 5 real eigenvalues and 9 pairs (2 parts each); not the zero
    assert np.max(np.abs(fit.residuals)) < 1.0


def test_refit_is_a_small_move_inside_proposition_2(fit):
    assert all(fit.conditions.values())
    # The last printed digit of G: within 2 units of it.
    assert np.all(np.abs(fit.G - np.array(paper.PAPER_G)) < 2e-4)


def test_design_refit_g_json():
    proc = subprocess.run([sys.executable, '-m', 'smart_beam_core', 'design', '--refit-G',
                           '--json'], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)
    assert len(d['G_refit']) == 2 and d['G_start'] == list(paper.PAPER_G)
    assert abs(d['RC_refit_relative_error']) < 1e-4 and d['RC_paper'] == paper.PAPER_RC
