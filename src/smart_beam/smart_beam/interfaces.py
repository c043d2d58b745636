"""
What the nodes share with each other and with tools: names, queue depths, QoS, status keys.

Topic names are relative so that ``-r __ns:=/smart_beam`` (the default namespace) and
ordinary remapping work; ``/clock`` and ``/diagnostics`` are global as in any ROS system.
Importing this module does not import rclpy (the QoS helpers do, when called).
"""

NAMESPACE = '/smart_beam'

SENSOR_VOLTAGE = 'sensor_voltage'      # std_msgs/Float64, V, at each control instant
ACTUATOR_VOLTAGE = 'actuator_voltage'  # std_msgs/Float64, V
TIP_DISPLACEMENT = 'tip_displacement'  # geometry_msgs/PointStamped, m, at control instants
STATE = 'state'                        # std_msgs/Float64MultiArray, the model's states
SLIDING_VARIABLE = 'sliding_variable'  # std_msgs/Float64, s
APPLIED_VOLTAGE = 'applied_voltage'    # std_msgs/Float64, V, only with an excitation
#: std_msgs/Float64MultiArray, once per control period: every plant step of the period
#: (the run's first message: t = 0 alone), one row each, columns :data:`BEAM_SAMPLE_FIELDS`.
#: One message a period rather than two a plant step, because publishing is most of the
#: plant's real-time budget.
BEAM_SAMPLES = 'beam_samples'
#: Columns of a ``beam_samples`` row: sim time, s; tip deflection, m; sensor voltage, V.
BEAM_SAMPLE_FIELDS = ('t_s', 'tip_displacement_m', 'sensor_voltage_V')
TIP_FORCE = 'tip_force'                # std_msgs/Float64, N at the tip, held until the next
TIP_IMPULSE = 'tip_impulse'            # std_msgs/Float64, N s at the tip, applied at once
CLOCK = '/clock'                       # rosgraph_msgs/Clock
DIAGNOSTICS = '/diagnostics'           # diagnostic_msgs/DiagnosticArray
RUN_EVENT = 'run_event'                # std_msgs/String, JSON: see run_event_text
RELEASE_SERVICE = 'release'            # std_srvs/Trigger, served by the plant

#: What the plant says on ``run_event``. ``release``: the beam was put back to its initial
#: deflection and let go (the ``release`` service); ``end``: the run covered its
#: ``duration`` and the plant exits.
RUN_EVENT_RELEASE = 'release'
RUN_EVENT_END = 'end'
RUN_EVENTS = (RUN_EVENT_RELEASE, RUN_EVENT_END)

PLANT_NODE = 'plant'
CONTROLLER_NODE = 'controller'
LOGGER_NODE = 'logger'

#: Frame of the tip position: origin at the clamp, x along the undeformed beam.
CLAMP_FRAME = 'beam_clamp'

# Data readers keep a deep reliable queue, so that a subscriber descheduled for about
# 0.5 s catches up without loss: a keep-last queue drops its oldest samples once full.
DATA_DEPTH = 1000
# The plant's writers: acknowledgements come back about once per heartbeat period (0.1 s,
# the Fast DDS profiles), so at the lock-step rate (up to 10 k samples/s) and through a
# logger's stalls a shallow history would overwrite samples not yet acknowledged.
PLANT_PUBLISH_DEPTH = 50_000
# The controller's writers answer at the same rate in lock-step, so they keep as deep a
# history: a logger lagging seconds behind a lock-step run must still get every command.
CONTROLLER_PUBLISH_DEPTH = 50_000
# The plant's command reader: commands queued while the plant is busy or descheduled
# (10 kHz for a 100 ms stall = 1000); every command of a flood is taken and counted.
PLANT_COMMAND_DEPTH = 20_000
# The controller's sample reader: only the newest sample matters, so a short queue spares
# a catch-up burst of stale samples after a stall.
CONTROLLER_SAMPLE_DEPTH = 10
# The logger's readers: it may be descheduled for seconds (or lag behind a lock-step
# run); the reader cache holds the backlog instead of dropping it.
LOGGER_DEPTH = 200_000
# The plant's and the logger's disturbance readers: taps come by hand or from a script;
# a burst of this many queued while the plant is busy is still taken and counted.
DISTURBANCE_DEPTH = 1000
# Run events: a handful per run; a late joiner (transient local) gets the last ones.
RUN_EVENT_DEPTH = 10


def data_qos(depth: int = DATA_DEPTH):
    """
    Return the reliable, volatile, keep-last QoS used on every data topic.

    Parameters
    ----------
    depth : int
        History depth in messages.

    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def clock_qos():
    """
    Return the QoS of ``/clock``: reliable, so it also matches best-effort readers.

    1000 deep: a lock-step plant sends 100 a second of beam at tens of times real time, and a
    reader a second behind (a probe, a viewer on a busy machine) must not lose any.
    """
    return data_qos(depth=1000)


def diagnostics_qos():
    """Return the QoS of ``/diagnostics``."""
    return data_qos(depth=100)


def run_event_qos():
    """
    Return the QoS of ``run_event``: reliable, transient local, keep last.

    A reader that joins while the plant runs gets its last :data:`RUN_EVENT_DEPTH` events.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RUN_EVENT_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def run_event_text(event: str, t_s: float, **fields) -> str:
    """
    Return the ``data`` of a ``run_event`` message: one JSON object.

    ``{"event": "release" | "end", "t_s": <sim time, s>, ...}``; a ``release`` adds
    ``"release"`` (its number in the run, 1 for the first again), an ``end`` adds
    ``"messages"`` (topic, relative: count of the run's messages as the plant saw them,
    published or, for ``actuator_voltage``, taken) and ``"answer_pending"`` (true: the
    controller had not yet answered the run's last sample, and may). JSON writes floats
    with ``repr``: ``t_s`` reads back exactly.
    """
    import json
    if event not in RUN_EVENTS:
        raise ValueError(f'run event {event!r}: allowed {", ".join(RUN_EVENTS)}')
    return json.dumps(dict({'event': event, 't_s': float(t_s)}, **fields), sort_keys=True)


def parse_run_event(text: str) -> dict:
    """
    Read the ``data`` of a ``run_event`` message (see :func:`run_event_text`).

    Raises
    ------
    ValueError
        One line saying what is wrong (not JSON, an unknown event, no sim time >= 0).

    """
    import json
    import math
    try:
        event = json.loads(text)
    except ValueError:
        raise ValueError(f'run event {text[:80]!r}: not JSON') from None
    if not isinstance(event, dict) or event.get('event') not in RUN_EVENTS:
        raise ValueError(f'run event {text[:80]!r}: "event" must be one of '
                         f'{", ".join(RUN_EVENTS)}')
    t_s = event.get('t_s')
    if isinstance(t_s, bool) or not isinstance(t_s, (int, float)) \
            or not (math.isfinite(t_s) and t_s >= 0):
        raise ValueError(f'run event {text[:80]!r}: "t_s" must be a sim time >= 0 s')
    event['t_s'] = float(t_s)
    return event


def time_from_seconds(t_s: float):
    """
    Split a non-negative time in seconds into ``(sec, nanosec)`` integers.

    The split goes through integer nanoseconds so that a stamp of ``k * dt`` round-trips
    to the same ``float`` in the logger for every step of a run.
    """
    ns = int(round(t_s * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


def seconds_from_stamp(stamp) -> float:
    """Return a ``builtin_interfaces/Time`` as seconds (float)."""
    return stamp.sec + stamp.nanosec * 1e-9


def cdr_header_stamp_ns(cdr: bytes) -> int:
    """
    Stamp (ns) of a serialised message that starts with a ``std_msgs/Header``.

    CDR: a 4-byte encapsulation header, then ``stamp.sec`` (int32) and ``stamp.nanosec``
    (uint32), little-endian when the encapsulation says so (``00 01``), else big-endian.
    """
    import struct
    fmt = '<iI' if cdr[1] == 1 else '>iI'
    sec, nanosec = struct.unpack_from(fmt, cdr, 4)
    return sec * 1_000_000_000 + nanosec


def cdr_float64(cdr: bytes) -> float:
    """
    Return the ``data`` of a serialised ``std_msgs/Float64``: the double after the header.

    Little-endian when the encapsulation's second byte is odd (``00 01``, XCDR1 or XCDR2),
    else big-endian. The plant's command and the controller's sample are taken so, raw:
    building a Python message for one double costs more than the double.
    """
    import struct
    return struct.unpack_from('<d' if cdr[1] & 1 else '>d', cdr, 4)[0]


def beam_samples_layout(n_steps: int):
    """Return the ``std_msgs/MultiArrayLayout`` of ``beam_samples`` with ``n_steps`` rows."""
    from std_msgs.msg import MultiArrayDimension, MultiArrayLayout
    width = len(BEAM_SAMPLE_FIELDS)
    return MultiArrayLayout(dim=[
        MultiArrayDimension(label='plant_step', size=n_steps, stride=n_steps * width),
        MultiArrayDimension(label=','.join(BEAM_SAMPLE_FIELDS), size=width, stride=width)])


def beam_sample_rows(data) -> list:
    """
    Return the rows ``(t_ns, tip_m, sensor_V)`` of a ``beam_samples`` message's ``data``.

    ``t_ns`` is the step's sim time in whole ns, as :func:`time_from_seconds` stamps it.

    Raises
    ------
    ValueError
        If ``data`` is not a whole number of rows.

    """
    width = len(BEAM_SAMPLE_FIELDS)
    if len(data) % width:
        raise ValueError(f'beam_samples: {len(data)} values is not a whole number of '
                         f'{width}-value rows')
    return [(int(round(data[i] * 1e9)), data[i + 1], data[i + 2])
            for i in range(0, len(data), width)]


class PlantStatus:
    """Keys of the plant's status on ``/diagnostics`` (values are strings; units in the keys)."""

    MODE = 'mode'
    STARTED = 'started'
    FINISHED = 'finished'
    RELEASES = 'releases'
    SIM_TIME_S = 'sim_time_s'
    WALL_ELAPSED_S = 'wall_elapsed_s'
    SIM_PER_WALL = 'sim_per_wall'
    DRIFT_S = 'drift_s'
    MAX_ABS_DRIFT_S = 'max_abs_drift_s'
    STEPS = 'steps'
    STEP_RATE_HZ = 'step_rate_hz'
    TICK_RATE_HZ = 'tick_rate_hz'
    OVERRUNS = 'overruns'
    MAX_BACKLOG_S = 'max_backlog_s'
    SCHEDULING = 'scheduling'
    SLIPS = 'slips'
    SLIPPED_S = 'slipped_s'
    COMMANDS = 'commands'
    COMMAND_RATE_HZ = 'command_rate_hz'
    COMMANDS_CLAMPED = 'commands_clamped'
    COMMANDS_REJECTED = 'commands_rejected'
    MISSED_COMMANDS = 'missed_commands'
    CAUGHT_UP_ANSWERED = 'caught_up_answered'
    CAUGHT_UP_HELD = 'caught_up_held'
    LOCKSTEP_TIMEOUTS = 'lockstep_timeouts'
    APPLIED_VOLTAGE_V = 'applied_voltage_V'
    VOLTAGE_LIMIT_V = 'voltage_limit_V'
    WATCHDOG = 'watchdog'
    WATCHDOG_TRIPS = 'watchdog_trips'
    LATENCY_P50_MS = 'latency_p50_ms'
    LATENCY_P99_MS = 'latency_p99_ms'
    LATENCY_MAX_MS = 'latency_max_ms'
    LATENCY_SAMPLES = 'latency_samples'
    WORK_P50_MS = 'work_p50_ms'
    WORK_P99_MS = 'work_p99_ms'
    TIP_M = 'tip_m'
    STATE_FINITE = 'state_finite'
    TIP_FORCE_N = 'tip_force_N'
    TIP_FORCES_ACCEPTED = 'tip_forces_accepted'
    TIP_FORCES_REJECTED = 'tip_forces_rejected'
    TIP_IMPULSES_ACCEPTED = 'tip_impulses_accepted'
    TIP_IMPULSES_REJECTED = 'tip_impulses_rejected'
    LAST_TIP_IMPULSE_T_S = 'last_tip_impulse_t_s'
    SCHEDULE_ROWS = 'schedule_rows'
    SCHEDULE_ROWS_APPLIED = 'schedule_rows_applied'


class ControllerStatus:
    """Keys of the controller's status on ``/diagnostics``."""

    MODE = 'mode'
    LAW = 'law'
    FEEDBACK = 'feedback'
    PERIOD_S = 'period_s'
    SIM_TIME_S = 'sim_time_s'
    SAMPLES = 'samples'
    SAMPLE_RATE_HZ = 'sample_rate_hz'
    UPDATES = 'updates'
    UPDATE_RATE_HZ = 'update_rate_hz'
    DEADLINE_MISSES = 'deadline_misses'
    STALE_UPDATES = 'stale_updates'
    REJECTED_SAMPLES = 'rejected_samples'
    SATURATED = 'saturated'
    SATURATION_FRACTION = 'saturation_fraction'
    LAST_VOLTAGE_V = 'last_voltage_V'
    LAST_SLIDING_VARIABLE = 'last_sliding_variable'
    COMPUTE_P50_MS = 'compute_p50_ms'
    COMPUTE_P99_MS = 'compute_p99_ms'
    RESTARTS = 'restarts'
    DESIGN_TIME_S = 'design_time_s'
    SCHEDULING = 'scheduling'


class LoggerStatus:
    """Keys of the logger's status on ``/diagnostics``."""

    OUTPUT_DIR = 'output_dir'
    SEGMENT = 'segment'
    MESSAGES = 'messages'
    MESSAGE_RATE_HZ = 'message_rate_hz'
    TIP_SAMPLES = 'tip_samples'
    LAST_TIP_STAMP_S = 'last_tip_stamp_s'
    GAPS = 'gaps'
    MISSING_SAMPLES = 'missing_samples'
    FLUSHES = 'flushes'
    CSV_ROWS = 'csv_rows'


def status_keys(keys_class) -> tuple:
    """Return every key a status class such as :class:`PlantStatus` names, in order."""
    return tuple(v for k, v in vars(keys_class).items() if k.isupper())
