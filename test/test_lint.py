"""
The whole repository passes the ROS 2 linters, ament_flake8 and ament_pep257.

One configuration for every package: ``test/flake8.ini`` (ament's defaults, line length 100,
single quotes) and ament's own pep257 convention.
"""
import pathlib

from ament_flake8.main import main_with_errors
from ament_pep257.main import main as pep257_main
import pytest

REPO = pathlib.Path(__file__).resolve().parent.parent
FLAKE8_CONFIG = REPO / 'test' / 'flake8.ini'
# .ci is named by its file: ament_flake8 skips folders whose name starts with a dot.
PATHS = [str(REPO / 'src'), str(REPO / 'test'), str(REPO / '.ci' / 'test_counts.py')]


@pytest.fixture
def in_repo(monkeypatch):
    """Run from the repository root: ament_flake8 skips the dot and underscore folders below."""
    monkeypatch.chdir(REPO)


def test_flake8(in_repo):
    rc, errors = main_with_errors(
        argv=['--config', str(FLAKE8_CONFIG), '--linelength', '100', *PATHS])
    assert rc == 0, f'{len(errors)} flake8 errors:\n' + '\n'.join(errors)


def test_pep257(in_repo):
    rc = pep257_main(argv=PATHS)
    assert rc == 0, 'docstrings do not follow pep257 (errors above, in the captured output)'
