"""
smart_beam_core: the ROS-free model, reduction, sliding mode control and experiments.

Typical use (also from a notebook)::

    from smart_beam_core import (build_beam_model, load_controller_config, load_model_config,
                                 simulate)
    model = build_beam_model(load_model_config("config/beam.yaml"))
    result = simulate(model, load_controller_config("config/controller.yaml"), duration=5.0)
    result.summary()
"""

from .config import (ConfigError, ControllerConfig, default_config_path, load_controller_config,
                     load_model_config, ModelConfig)
from .controller import build_controller, design_controller
from .experiment import simulate, summarize
from .model import build_beam_model
from .plant import BeamPlant

__all__ = [
    'BeamPlant', 'ConfigError', 'ControllerConfig', 'ModelConfig', 'build_beam_model',
    'build_controller', 'default_config_path', 'design_controller', 'load_controller_config',
    'load_model_config', 'simulate', 'summarize',
]
