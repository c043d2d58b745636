"""Shared fixtures of the core tests: the default model and controller configuration."""

from pathlib import Path

import pytest

from smart_beam_core.config import load_controller_config, load_model_config
from smart_beam_core.model import build_beam_model

CONFIG_DIR = Path(__file__).resolve().parent.parent / "config"


def pytest_configure(config):
    config.addinivalue_line('markers', 'slow: takes a minute or more (deselect with -m "not slow")')


@pytest.fixture(scope="session")
def model_cfg():
    return load_model_config(CONFIG_DIR / "beam.yaml")


@pytest.fixture(scope="session")
def ctrl_cfg():
    return load_controller_config(CONFIG_DIR / "controller.yaml")


@pytest.fixture(scope="session")
def model(model_cfg):
    return build_beam_model(model_cfg)
