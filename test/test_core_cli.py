"""The smart-beam CLI: design and simulate, as a user runs them."""

import csv
import json
import subprocess
import sys

import pytest

from conftest import CONFIG_DIR


def run_cli(*args, timeout=300):
    proc = subprocess.run([sys.executable, "-m", "smart_beam_core", *args], capture_output=True,
                          text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_design_json_has_the_tables():
    d = json.loads(run_cli("design", "--json"))
    f = d["natural_frequencies_hz"]
    assert len(f) == 12 and f == sorted(f) and f[0] == pytest.approx(11.878, rel=1e-4)
    assert len(d["open_loop_eigenvalues"]) == 24 and len(d["closed_loop_eigenvalues"]) == 24
    hsv = d["hankel_singular_values"]
    assert len(hsv) == 24 and hsv == sorted(hsv, reverse=True)
    assert d["G"] == [4.5552, -2.5701]
    assert d["RC"] > d["RO"] > 0


def test_design_text_shows_paper_values_beside_the_model():
    out = run_cli("design")
    assert "Table 2" in out and "Table 3" in out and "Table 4" in out
    assert "153.5" in out and "typo" in out and "R^C" in out


def test_simulate_json_and_files(tmp_path):
    out = json.loads(run_cli("simulate", "--json", "--feedback", "state", "--switching", "atan",
                             "--out", str(tmp_path)))
    for key in ("tip_peak_2p4_2p6_mm", "settling_time_0p2mm_s", "u_rms_4_5_V", "saturation_fraction"):
        assert key in out
    assert out["tip_peak_2p4_2p6_mm"] <= 0.25
    names = {p.name for p in tmp_path.iterdir()}
    assert {"closed_loop.csv", "open_loop.csv", "tip.png", "voltage.png", "sliding_variable.png", "bode.png"} <= names
    with open(tmp_path / "closed_loop.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 10001 and float(rows[0]["tip_displacement_m"]) == pytest.approx(0.015)


def test_simulate_open_loop(tmp_path):
    out = json.loads(run_cli("simulate", "--json", "--open-loop", "--no-figures", "--out", str(tmp_path)))
    assert 3.3 <= out["tip_peak_2p4_2p6_mm"] <= 3.7 and out["saturation_fraction"] == 0.0


def test_bad_option_is_a_usage_error():
    proc = subprocess.run([sys.executable, "-m", "smart_beam_core", "simulate", "--period", "-1"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "allowed > 0" in proc.stderr and "Traceback" not in proc.stderr


def test_robustness_takes_a_controller_file_and_names_a_bad_one(tmp_path):
    bad = tmp_path / "controller_bad.yaml"
    text = (CONFIG_DIR / "controller.yaml").read_text().replace("mode_process_noise: [", "mode_process_noise: [-1.0, ")
    bad.write_text(text)
    proc = subprocess.run([sys.executable, "-m", "smart_beam_core", "robustness", "--controller", str(bad)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "controller_bad.yaml: observer.mode_process_noise:" in lines[0]
    assert "negative entry -1.0" in lines[0]


def test_simulate_with_a_disturbance_schedule(tmp_path):
    schedule = tmp_path / 'tap.csv'
    schedule.write_text('t_s,tip_force_N,tip_impulse_Ns\n0.5,0.5,0.004\n1.0,0,0\n')
    run_cli('simulate', '--json', '--no-figures', '--duration', '1.5', '--disturbance',
            str(schedule), '--out', str(tmp_path))
    with open(tmp_path / 'closed_loop.csv') as f:
        rows = list(csv.DictReader(f))
    force = [float(r['tip_force_N']) for r in rows]
    assert force[999] == 0.0 and force[1000] == 0.5 and force[2000] == 0.0  # 0.5 ms steps
    schedule.write_text('t_s,tip_force_N\n0.5,inf\n')
    proc = subprocess.run([sys.executable, '-m', 'smart_beam_core', 'simulate', '--no-figures',
                           '--disturbance', str(schedule), '--out', str(tmp_path)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and 'tap.csv: row 1: tip_force_N' in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
