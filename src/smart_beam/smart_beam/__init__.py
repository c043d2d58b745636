"""
ROS 2 node suite for the smart beam: plant, controller and logger nodes and a bringup.

The nodes are thin adapters around :mod:`smart_beam_core`; all physics (model, exact
discretisation, sliding mode controller, observer) lives there.
"""

__all__ = ['__version__']
__version__ = '0.1.0'
