"""
Process entry point shared by the nodes: init, spin, clean shutdown, one-line errors.

rclpy's own signal handlers are replaced by handlers that only set a flag: the node then
leaves the spin loop, gets a chance to drain and close its files (the logger must not lose
the tail of a run), and exits 0. Start-up errors (bad parameters, bad config files) print
one line naming the problem and exit 2, without a traceback.
"""
from __future__ import annotations

import os
import signal
import sys
from typing import Callable, List, NoReturn, Optional

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from .params import ParameterError
from .realtime import enter_realtime

EXIT_OK = 0
EXIT_BAD_CONFIG = 2


class StartupError(RuntimeError):
    """A node cannot start; ``str()`` is the one-line reason."""


def _config_errors():
    errors = [ParameterError, StartupError]
    try:
        from smart_beam_core.config import ConfigError
        errors.append(ConfigError)
    except ImportError:  # the core is missing: the import error itself will be reported
        pass
    return tuple(errors)


def make_executor(context, kind: Optional[str] = None):
    """
    Return the executor of a node process.

    ``kind`` (default ``$SMART_BEAM_EXECUTOR``, else ``events``): ``events`` is rclpy's
    EventsExecutor, whose per-callback overhead (about 13 us here) is a tenth of the
    SingleThreadedExecutor's, which matters at the plant's 4-5 k messages/s; ``single``
    is the SingleThreadedExecutor. The EventsExecutor busy-loops without a timeout, so
    :func:`run_node` always spins it with one.
    """
    kind = kind or os.environ.get('SMART_BEAM_EXECUTOR', 'events')
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == 'single':
        return SingleThreadedExecutor(context=context)
    raise StartupError(f"SMART_BEAM_EXECUTOR={kind!r}: must be 'events' or 'single'")


def run_node(make_node: Callable[[rclpy.context.Context], object], name: str,
             argv: Optional[List[str]] = None, spin_timeout_s: float = 0.05) -> int:
    """
    Create a node with ``make_node(context)``, spin it until SIGINT/SIGTERM, return an exit code.

    Parameters
    ----------
    make_node : callable
        Builds the node. The node may define ``wants_exit`` (bool attribute: leave the
        loop, e.g. a plant that finished its ``duration``), ``drain(executor)`` and
        ``close()`` (called once after the loop, before the node is destroyed), and
        ``realtime_priority`` (SCHED_FIFO priority to ask for, 0 = none:
        :func:`smart_beam.realtime.enter_realtime`, whose report becomes ``node.realtime``).
    name : str
        Executable name used as the prefix of error lines.
    argv : list of str, optional
        Command line including ROS arguments; ``sys.argv`` by default.
    spin_timeout_s : float
        Wall timeout of each ``spin_once`` in s, bounding the reaction time to signals.

    """
    argv = sys.argv if argv is None else argv
    stop = {'signal': None}

    def on_signal(signum, _frame):
        stop['signal'] = signum

    context = rclpy.context.Context()
    try:
        rclpy.init(args=argv, context=context, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # bad --ros-args: rcl's message is already one line
        print(f'{name}: error: {exc}', file=sys.stderr)
        return EXIT_BAD_CONFIG
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node = executor = None
    try:
        try:
            node = make_node(context)
        except _config_errors() as exc:
            print(f'{name}: error: {exc}', file=sys.stderr)
            return EXIT_BAD_CONFIG
        executor = make_executor(context)
        executor.add_node(node)
        # After the node is built (its middleware threads exist) and before it spins.
        node.realtime = enter_realtime(getattr(node, 'realtime_priority', 0),
                                       node.get_logger().warn)
        if node.realtime.policy == 'SCHED_FIFO':
            node.get_logger().info(f'scheduling: {node.realtime.summary}')
        try:
            while (stop['signal'] is None and context.ok()
                   and not getattr(node, 'wants_exit', False)):
                executor.spin_once(timeout_sec=spin_timeout_s)
            if hasattr(node, 'drain'):
                node.drain(executor)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        if hasattr(node, 'close'):
            node.close()
        return getattr(node, 'exit_code', EXIT_OK)
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        # Now, not at the interpreter's exit: the DDS participant says goodbye to its peers.
        context.destroy()


def exit_process(code: int) -> NoReturn:
    """
    End a node's process with ``code`` once :func:`run_node` has returned.

    Everything the node wrote is closed and its DDS participant destroyed by then, so the
    interpreter's own teardown (a full garbage collection over every module loaded, up to
    a second with matplotlib's) is skipped: stdio is flushed and the process exits.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # closed or a broken pipe: nothing left to save
            pass
    os._exit(code)
