"""Topic names, QoS profiles and small message helpers shared by the nodes.

Topic names are relative so that ``-r __ns:=/smart_beam`` (the default namespace) and
ordinary remapping work; ``/clock`` and ``/diagnostics`` are global as in any ROS system.
"""
import math

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

NAMESPACE = '/smart_beam'

SENSOR_VOLTAGE = 'sensor_voltage'      # std_msgs/Float64, V
ACTUATOR_VOLTAGE = 'actuator_voltage'  # std_msgs/Float64, V
TIP_DISPLACEMENT = 'tip_displacement'  # geometry_msgs/PointStamped, m, sim-time stamp
STATE = 'state'                        # std_msgs/Float64MultiArray, the model's states
SLIDING_VARIABLE = 'sliding_variable'  # std_msgs/Float64, s
CLOCK = '/clock'                       # rosgraph_msgs/Clock
DIAGNOSTICS = '/diagnostics'           # diagnostic_msgs/DiagnosticArray

PLANT_NODE = 'plant'
CONTROLLER_NODE = 'controller'
LOGGER_NODE = 'logger'

#: Frame of the tip position: origin at the clamp, x along the undeformed beam.
CLAMP_FRAME = 'beam_clamp'

# Depth 1 lost up to thousands of samples during this VM's stalls; a deep reliable
# queue lets a subscriber that was descheduled for ~0.5 s catch up without loss.
DATA_DEPTH = 1000


def data_qos(depth: int = DATA_DEPTH) -> QoSProfile:
    """Return the reliable, volatile, keep-last QoS used on every data topic.

    Parameters
    ----------
    depth : int
        History depth in messages.
    """
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def clock_qos() -> QoSProfile:
    """Return the QoS of ``/clock``: reliable, so it also matches best-effort readers."""
    return data_qos(depth=100)


def diagnostics_qos() -> QoSProfile:
    """Return the QoS of ``/diagnostics``."""
    return data_qos(depth=100)


def time_from_seconds(t_s: float):
    """Split a non-negative time in seconds into ``(sec, nanosec)`` integers.

    The split goes through integer nanoseconds so that a stamp of ``k * dt`` round-trips
    to the same ``float`` in the logger for every step of a run.
    """
    ns = int(round(t_s * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


def seconds_from_stamp(stamp) -> float:
    """Return a ``builtin_interfaces/Time`` as seconds (float)."""
    return stamp.sec + stamp.nanosec * 1e-9


def is_finite(value: float) -> bool:
    """Return True when ``value`` is a finite real number."""
    return math.isfinite(value)
