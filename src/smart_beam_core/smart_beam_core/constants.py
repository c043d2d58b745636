"""
The suite's timing and actuator figures, each written only here.

The controller's defaults (:class:`smart_beam_core.config.ControllerConfig`), the nodes'
parameter schema (``smart_beam.schema``) and the core's tools read them;
``test_param_schema`` checks that ``config/controller.yaml`` gives the same values. This
module imports nothing, so that a command's options can take them without loading the core.
"""

#: Plant integration step, s: an exact zero-order hold that divides the control period.
PLANT_STEP_S = 0.0005
#: Control period, s: the zero-order hold of the commands (``period`` of controller.yaml).
CONTROL_PERIOD_S = 0.0025
#: Actuator saturation, V (``voltage_limit`` of controller.yaml).
VOLTAGE_LIMIT_V = 200.0
