"""
A small process supervisor for the nodes, for ``smart-beam run`` and the tests.

It runs where ``ros2 launch`` is not installed (the PyPI wheels of ``make setup`` have no
launch_ros), and gives what a launch file does not: a free ROS domain, the transport profile,
per-node logs, and a stop that escalates and always reaps. On a full ROS 2 install the
shipped launch file runs the same three nodes (``ros2 launch smart_beam
smart_beam.launch.yaml``).

Each node runs as ``sys.executable -m smart_beam.<node>_node --ros-args ...`` in its own
session (so a signal to the supervisor's terminal does not reach it twice), with its
output in a log file, optionally behind a command prefix (``ip netns exec <host>``: a node
of another host in the two-host test). :meth:`NodeProcess.stop` sends SIGINT, escalates to
SIGKILL after a timeout, and always waits, so no zombie or orphan outlives a run.

The ROS environment of a run (:func:`ros_env`): ``ROS_DOMAIN_ID`` (see
:func:`allocate_domain_id`) and a Fast DDS profile beside this module. ``loopback`` (the
default, every test and ``make run``): ``fastdds_loopback_udp.xml``, UDP on 127.0.0.1 only
(nothing leaves the machine). ``lan`` (nodes on several hosts): ``fastdds_lan_udp.xml``,
UDP on every interface with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET and ROS_STATIC_PEERS.
Both without shared memory (a participant killed with SIGKILL then leaves nothing behind
that a restarted node would trip over) and with a 3 s lease; the files say more.
"""
from __future__ import annotations

import fcntl
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time
from typing import Dict, IO, List, Optional, Sequence

import yaml

from .interfaces import NAMESPACE

NODE_MODULES = {
    'plant': 'smart_beam.plant_node',
    'controller': 'smart_beam.controller_node',
    'logger': 'smart_beam.logger_node',
    'live': 'smart_beam.live',
}
DOMAIN_MIN, DOMAIN_MAX = 0, 101
_LOCK_DIR = pathlib.Path(tempfile.gettempdir()) / 'smart_beam_domain_locks'


FASTDDS_PROFILE = pathlib.Path(__file__).resolve().with_name('fastdds_loopback_udp.xml')
FASTDDS_LAN_PROFILE = pathlib.Path(__file__).resolve().with_name('fastdds_lan_udp.xml')

#: ``--network`` choices: ``loopback`` (every node on this host, nothing leaves it) or
#: ``lan`` (nodes on several hosts, the standard ROS 2 settings: see doc/two_hosts.md).
NETWORKS = ('loopback', 'lan')

#: Transport and discovery of every smart_beam run on one host: see :data:`FASTDDS_PROFILE`.
#: SYSTEM_DEFAULT, because rmw_fastrtps replaces the profile's transports for LOCALHOST.
MIDDLEWARE_ENV = {
    'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',
    'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT',
    'FASTRTPS_DEFAULT_PROFILES_FILE': str(FASTDDS_PROFILE),  # Fast DDS 2.x (Jazzy)
    'FASTDDS_DEFAULT_PROFILES_FILE': str(FASTDDS_PROFILE),   # Fast DDS 3.x
}
#: The same over a network (``--network lan``): UDP on every interface, no shared memory,
#: the 3 s lease (:data:`FASTDDS_LAN_PROFILE`); discovery by rmw's SUBNET range, which
#: leaves the profile's transports as they are and adds the hosts of ROS_STATIC_PEERS.
LAN_MIDDLEWARE_ENV = {
    'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',
    'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
    'FASTRTPS_DEFAULT_PROFILES_FILE': str(FASTDDS_LAN_PROFILE),
    'FASTDDS_DEFAULT_PROFILES_FILE': str(FASTDDS_LAN_PROFILE),
}
# ROS_LOCALHOST_ONLY is deprecated and would override the range; the profile would make
# FASTDDS_BUILTIN_TRANSPORTS moot, but a stale value should not confuse whoever reads env.
_DROPPED = ('ROS_LOCALHOST_ONLY', 'FASTDDS_BUILTIN_TRANSPORTS')


def _apply_middleware(env, network: str = 'loopback',
                      static_peers: Optional[Sequence[str]] = None) -> None:
    if network not in NETWORKS:
        raise ValueError(f'network {network!r}: must be one of {list(NETWORKS)}')
    for key in _DROPPED:
        env.pop(key, None)
    if network == 'loopback':
        env.pop('ROS_STATIC_PEERS', None)  # unicast to other hosts: not on loopback
        env.update(MIDDLEWARE_ENV)
        return
    env.update(LAN_MIDDLEWARE_ENV)
    if static_peers is not None:
        env['ROS_STATIC_PEERS'] = lan_static_peers(static_peers)


def lan_static_peers(hosts: Sequence[str]) -> str:
    """
    ``ROS_STATIC_PEERS`` for ``hosts`` (addresses or names of the other hosts).

    With static peers, Fast DDS sends its discovery to them instead of to the multicast
    group, so the nodes of this host would no longer find each other: 127.0.0.1 is added.
    An empty list leaves discovery to multicast.
    """
    peers = [h.strip() for h in hosts if h.strip()]
    if peers and '127.0.0.1' not in peers:
        peers.append('127.0.0.1')
    return ';'.join(peers)


def ros_env(domain_id: int, base: Optional[Dict[str, str]] = None, network: str = 'loopback',
            static_peers: Optional[Sequence[str]] = None) -> Dict[str, str]:
    """
    Return an environment for nodes on ``domain_id``.

    Parameters
    ----------
    domain_id : int
        ROS domain.
    base : dict, optional
        Environment to start from (default: this process's).
    network : str
        ``loopback``: restricted to this machine (127.0.0.1, :data:`FASTDDS_PROFILE`).
        ``lan``: :data:`LAN_MIDDLEWARE_ENV`, for nodes on several hosts.
    static_peers : sequence of str, optional
        ``lan`` only: the other hosts, into ``ROS_STATIC_PEERS`` (see :func:`lan_static_peers`);
        None keeps the ``ROS_STATIC_PEERS`` of ``base``.

    """
    env = dict(os.environ if base is None else base)
    _apply_middleware(env, network, static_peers)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def use_ros_env_in_this_process(network: str = 'loopback',
                                static_peers: Optional[Sequence[str]] = None) -> None:
    """
    Give this process the middleware settings of :func:`ros_env` (not the domain id).

    For an in-process node (a test probe, a benchmark's watcher) that joins the nodes'
    graph; call it before the process's first ``rclpy.init``, when Fast DDS reads its
    profile.
    """
    _apply_middleware(os.environ, network, static_peers)


class DomainLease:
    """
    An exclusive claim on a ROS domain id among smart_beam runs on this machine.

    A lock file per id, held with ``flock`` for the lease's lifetime; the kernel drops it
    when the process dies, so a crashed run never keeps an id.
    """

    def __init__(self, domain_id: int, fd: Optional[int]) -> None:
        self.domain_id = domain_id
        self._fd = fd

    def release(self) -> None:
        """Give the id back."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> 'DomainLease':
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _try_lock(domain_id: int) -> Optional[int]:
    _LOCK_DIR.mkdir(exist_ok=True)
    fd = os.open(_LOCK_DIR / f'{domain_id}.lock', os.O_CREAT | os.O_RDWR, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return fd
    except OSError:
        os.close(fd)
        return None


def allocate_domain_id(preferred: Optional[int] = None, lo: int = 1,
                       hi: int = DOMAIN_MAX) -> DomainLease:
    """
    Lease a domain id: ``preferred`` if given (shared if another run holds it), else a free one.

    Parameters
    ----------
    preferred : int, optional
        An explicit id (``--domain-id`` or ``$ROS_DOMAIN_ID``); used even when it is busy.
    lo, hi : int
        Inclusive search range for a free id.

    """
    if preferred is not None:
        if not DOMAIN_MIN <= preferred <= DOMAIN_MAX:
            raise ValueError(f'domain id {preferred}: allowed {DOMAIN_MIN}-{DOMAIN_MAX}')
        return DomainLease(preferred, _try_lock(preferred))
    span = hi - lo + 1
    start = os.getpid() % span  # spreads concurrent runs over the range
    for i in range(span):
        d = lo + (start + i) % span
        fd = _try_lock(d)
        if fd is not None:
            return DomainLease(d, fd)
    raise RuntimeError(f'no free ROS domain id in {lo}-{hi}')


def write_override_file(path: os.PathLike, node: str, overrides: Dict[str, object]) -> str:
    """
    Write ``overrides`` as a ROS parameter file for ``node``; return its path.

    rcl gives a node-specific section of a parameter file precedence over ``-p`` on the
    command line, so overrides of such parameters go in a second file, which wins over
    the first because it comes later.
    """
    text = yaml.safe_dump({f'/**/{node}': {'ros__parameters': dict(overrides)}},
                          default_flow_style=False)
    pathlib.Path(path).write_text(text)
    return str(path)


def node_command(node: str, params_file=None,
                 overrides: Optional[Dict[str, object]] = None,
                 namespace: str = NAMESPACE, use_sim_time: bool = True,
                 override_file: Optional[os.PathLike] = None) -> List[str]:
    """
    Return the command line of one node.

    Parameters
    ----------
    node : str
        ``plant``, ``controller`` or ``logger``.
    params_file : str or sequence of str, optional
        ROS parameter file(s) (``config/smart_beam.yaml``, then any a user gave), passed
        in this order: a later file wins.
    overrides : dict, optional
        Parameters that win over the files: written to ``override_file`` (passed as the
        last ``--params-file``, in a node section, so it also wins over node sections of
        the files) when given, else passed as ``-p name:=value``.
    namespace : str
        Namespace the node is remapped to (``__ns``).
    use_sim_time : bool
        The node's ``use_sim_time`` parameter (passed with the overrides).
    override_file : path-like, optional
        File the overrides are written to; None: ``-p`` arguments.

    """
    overrides = dict(overrides or {})
    overrides['use_sim_time'] = use_sim_time
    cmd = [sys.executable, '-m', NODE_MODULES[node], '--ros-args', '-r', f'__ns:={namespace}']
    files = [params_file] if isinstance(params_file, (str, os.PathLike)) else (params_file or [])
    for path in files:
        cmd += ['--params-file', str(path)]
    if override_file is not None:
        cmd += ['--params-file', write_override_file(override_file, node, overrides)]
        return cmd
    for name, value in overrides.items():
        cmd += ['-p', f'{name}:={ros_value_text(value)}']
    return cmd


def ros_value_text(value: object) -> str:
    """``value`` as written after ``-p name:=`` (rcl reads it as YAML)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str) and value == '':
        return '""'
    return str(value)


#: Nice value of each node, best effort (needs CAP_SYS_NICE to go below 0; else the node
#: runs at the default). The plant and controller are the control loop: a controller
#: descheduled for 20 ms while the plant runs trips the watchdog (0 V), and on two cores
#: they share the CPU with the logger and whatever else runs (a test, a probe).
NODE_NICE = {'plant': -10, 'controller': -10, 'logger': 0, 'live': 15}


def _child_setup(parent_pid: int, nice: int = 0):
    """
    Return a ``preexec_fn`` that ties the child to its parent and sets its nice value.

    The child gets SIGINT when its parent dies (Linux ``PR_SET_PDEATHSIG``); its nice value
    is set best effort. Nodes run in sessions of their own, so nothing else stops them when
    a supervisor is killed without its clean-up (a SIGKILL, a SIGTERM to pytest): an orphan
    would keep its cores and its ROS domain. SIGINT, not SIGKILL, so that the logger still
    closes its files. The kernel ties this to the *thread* that started the child: start
    nodes from a thread that outlives them (the main one).
    """
    def preexec() -> None:
        if nice:
            try:
                os.setpriority(os.PRIO_PROCESS, 0, nice)
            except OSError:
                pass  # not permitted: the default priority
        try:
            import ctypes
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGINT, 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # not Linux: only the supervisor's stop() ends it
            return
        if os.getppid() != parent_pid:  # the parent died before prctl took effect
            os.kill(os.getpid(), signal.SIGINT)
    return preexec


class NodeProcess:
    """
    One node process; its stdout and stderr go to ``log_path``.

    The node gets SIGINT if the process that started it dies, and its nice value from
    :data:`NODE_NICE` (see :func:`_child_setup`).
    """

    def __init__(self, name: str, cmd: Sequence[str], env: Dict[str, str],
                 log_path: Optional[os.PathLike] = None, cwd: Optional[str] = None,
                 nice: int = 0) -> None:
        self.name = name
        self.cmd = list(cmd)
        self.log_path = pathlib.Path(log_path) if log_path else None
        self._log: Optional[IO] = open(self.log_path, 'wb') if self.log_path else None
        out = self._log if self._log is not None else subprocess.DEVNULL
        self.popen = subprocess.Popen(self.cmd, env=env, cwd=cwd, stdout=out,
                                      stderr=subprocess.STDOUT, start_new_session=True,
                                      preexec_fn=_child_setup(os.getpid(), nice))
        self.pid = self.popen.pid

    @property
    def returncode(self) -> Optional[int]:
        """Exit status, or None while running."""
        return self.popen.poll()

    def running(self) -> bool:
        """Return True while the process runs."""
        return self.popen.poll() is None

    def wait(self, timeout: Optional[float] = None) -> Optional[int]:
        """Wait up to ``timeout`` s; return the exit status or None if still running."""
        try:
            return self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def send_signal(self, signum: int) -> None:
        """Send ``signum`` if the process still runs."""
        if self.popen.poll() is None:
            try:
                self.popen.send_signal(signum)
            except ProcessLookupError:
                pass

    def kill(self) -> int:
        """SIGKILL and wait."""
        self.send_signal(signal.SIGKILL)
        return self.popen.wait()

    def stop(self, timeout: float = 10.0, signum: int = signal.SIGINT) -> int:
        """Stop the node: send ``signum``, SIGKILL it after ``timeout`` s; return the status."""
        self.send_signal(signum)
        code = self.wait(timeout)
        if code is None:
            code = self.kill()
        self.close_log()
        return code

    def close_log(self) -> None:
        """Close the log file handle (the process keeps its own until it exits)."""
        if self._log is not None:
            self._log.close()
            self._log = None

    def output(self) -> str:
        """Return the log written so far (empty without a log file)."""
        if self.log_path is None or not self.log_path.exists():
            return ''
        return self.log_path.read_text(errors='replace')


class Supervisor:
    """
    Start nodes, watch them, and stop them all (last started first).

    Use as a context manager so that an exception or Ctrl-C still stops every node.

    Parameters
    ----------
    domain_id : int
        ROS domain of the nodes.
    log_dir : path-like
        Where each node's output (``<name>.log``) and override file go.
    params_file : str or sequence of str, optional
        ROS parameter file(s) of every node, in order (a later one wins).
    namespace : str
        Node namespace.
    cwd : str, optional
        Working directory of the nodes.
    network, static_peers
        As in :func:`ros_env`.

    """

    def __init__(self, domain_id: int, log_dir: os.PathLike, params_file=None,
                 namespace: str = NAMESPACE, cwd: Optional[str] = None,
                 network: str = 'loopback',
                 static_peers: Optional[Sequence[str]] = None) -> None:
        self.domain_id = domain_id
        self.network = network
        self.env = ros_env(domain_id, network=network, static_peers=static_peers)
        self.log_dir = pathlib.Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.params_file = params_file
        self.namespace = namespace
        self.cwd = cwd
        self.procs: Dict[str, NodeProcess] = {}

    def start(self, node: str, overrides: Optional[Dict[str, object]] = None,
              name: Optional[str] = None, prefix: Sequence[str] = (),
              env: Optional[Dict[str, str]] = None) -> NodeProcess:
        """
        Start ``node`` (plant, controller, logger) with parameter overrides.

        ``prefix`` goes before the command (``['ip', 'netns', 'exec', 'hostb']``: another
        network namespace); ``env`` replaces the supervisor's environment for this node.
        """
        name = name or node
        cmd = node_command(node, self.params_file, overrides, self.namespace,
                           override_file=self.log_dir / f'{name}.params.yaml')
        return self._spawn(name, node, list(prefix) + cmd, env)

    def start_ros_args(self, node: str, ros_args: Sequence[str], name: Optional[str] = None,
                       prefix: Sequence[str] = ()) -> NodeProcess:
        """
        Start ``node`` with exactly ``--ros-args <ros_args>``, as ``ros2 run`` would.

        No namespace remap, no parameter file and no ``use_sim_time`` are added: the
        node's defaults and ``ros_args`` decide (the README's commands, run literally).
        """
        name = name or node
        cmd = [sys.executable, '-m', NODE_MODULES[node], '--ros-args', *ros_args]
        return self._spawn(name, node, list(prefix) + cmd, None)

    def _spawn(self, name: str, node: str, cmd: List[str],
               env: Optional[Dict[str, str]]) -> NodeProcess:
        proc = NodeProcess(name, cmd, self.env if env is None else env,
                           self.log_dir / f'{name}.log', cwd=self.cwd,
                           nice=NODE_NICE.get(node, 0))
        self.procs[name] = proc
        return proc

    def stop(self, name: str, timeout: float = 10.0, signum: int = signal.SIGINT) -> int:
        """Stop one node; return its exit status."""
        return self.procs[name].stop(timeout, signum)

    def stop_all(self, timeout: float = 10.0) -> Dict[str, int]:
        """Stop every node, in reverse start order; return their exit statuses."""
        codes = {}
        for name in reversed(list(self.procs)):
            codes[name] = self.procs[name].stop(timeout)
        return codes

    def failed(self) -> Dict[str, int]:
        """Nodes that exited with a non-zero status so far."""
        return {n: p.returncode for n, p in self.procs.items()
                if p.returncode not in (None, 0)}

    def __enter__(self) -> 'Supervisor':
        return self

    def __exit__(self, *exc) -> None:
        self.stop_all()


def wait_until(predicate, timeout: float, interval: float = 0.05) -> bool:
    """Poll ``predicate()`` until it is true or ``timeout`` s pass; return its last value."""
    end = time.monotonic() + timeout
    while True:
        if predicate():
            return True
        if time.monotonic() >= end:
            return False
        time.sleep(interval)


__all__ = ['DomainLease', 'NETWORKS', 'NodeProcess', 'Supervisor', 'allocate_domain_id',
           'lan_static_peers', 'node_command', 'ros_env', 'wait_until']
