"""Shared ROS wiring: QoS profiles, parameter declaration, the main() idiom, stamps."""

from __future__ import annotations

import faulthandler
import gc
import os
import re
import signal
import threading
from collections.abc import Callable
from dataclasses import dataclass

import rclpy
from builtin_interfaces.msg import Time
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from mrfdct_ros.nodes.entry import STOP
from mrfdct_ros.paths import find_data

__all__ = ['LATCHED_QOS', 'NEWEST_QOS', 'RECORDED_STREAM_QOS', 'SCHEDULING_SPECS', 'STREAM_QOS',
           'Range', 'apply_scheduling', 'declare_parameters', 'parameter_values', 'run_node',
           'run_nodes', 'seconds_from_stamp', 'stamp_from_seconds', 'use_fastdds_profiles']

# How long a node may take to leave once asked to stop (it takes about 0.25 s): below the
# 5 s after which ros2 launch escalates from SIGINT to SIGTERM.
TEARDOWN_LIMIT_S = 4.0

# Measurements and commands: reliable, keep-last (deep enough for a lockstep burst).
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
# Publishers of the recorded 1 kHz streams (measurements, references, truth, controller state)
# keep a second of samples: a reliable reader that falls behind for less than that (a recorder
# on a busy machine) still gets every one (test_recorded_streams.py). Five seconds (5000) were
# tried: in the next fresh-clone run the composed demo's client never saw its hold and two
# same-seed lockstep runs differed (not explained, one run), so it stays at a second. Depth
# does not enter QoS compatibility, and readers keep their own depth, so a controller sees no
# more stale samples than before.
# Transient-local, so that a recorder that asks for it (a capture with a sample window) gets
# the samples sent before its subscription matched: a publisher can match a new reader over
# a second late on a loaded machine. Volatile readers (the nodes, ros2 topic echo) match it
# as before and get no history.
RECORDED_STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                                 reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
# A control loop's input: only the newest sample counts, so none queue up behind a stall.
NEWEST_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
# Models, gear state, e-stop: late joiners get the last value.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

# a list default is a string array (the only kind the nodes declare)
_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
          float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}


@dataclass(frozen=True)
class Range:
    """Closed range of a numeric parameter, shown by `ros2 param describe` (ints: step 1)."""

    low: float
    high: float

    def descriptor_fields(self, kind: int) -> dict:
        """The ParameterDescriptor fields for a parameter of this type."""
        if kind == ParameterType.PARAMETER_INTEGER:
            return {'integer_range': [IntegerRange(from_value=int(self.low),
                                                   to_value=int(self.high), step=1)]}
        if kind == ParameterType.PARAMETER_DOUBLE:
            return {'floating_point_range': [FloatingPointRange(
                from_value=float(self.low), to_value=float(self.high), step=0.0)]}
        return {}

    def error(self, name: str, value) -> str | None:
        """Why value is outside this range, naming the parameter; None inside."""
        if isinstance(value, (int, float)) and not isinstance(value, bool) and \
                not self.low <= value <= self.high:
            return f'{name}: must be within {self.low}..{self.high}, got {value}'
        return None


# Every node's optional real-time set-up of its loop threads (applied by run_nodes).
SCHEDULING_SPECS = {
    'realtime_priority': (0, 'SCHED_FIFO priority 1..98 of the loop threads (the executor; '
                          "the driver's udp receive thread); 0: the normal scheduler. Needs "
                          'CAP_SYS_NICE or an rtprio limit (ulimit -r); without it the node '
                          'warns and runs normally', True, Range(0, 98)),
    'cpu_affinity': ('', 'CPUs of the loop threads, a string: "1" or "0,1" (on the command '
                     'line quoted, -p cpu_affinity:="\'1\'"); empty: any', True),
}


def _cpu_list(text: str) -> set[int]:
    return {int(part) for part in text.replace(' ', '').split(',') if part}


def _scheduling_error(values: dict) -> str | None:
    try:
        cpus = _cpu_list(values['cpu_affinity'])
    except ValueError:
        return f"cpu_affinity: {values['cpu_affinity']!r} is not a comma-separated CPU list"
    if cpus and not cpus <= os.sched_getaffinity(0):
        return (f'cpu_affinity: CPUs {sorted(cpus - os.sched_getaffinity(0))} are not '
                f'available (this process may use {sorted(os.sched_getaffinity(0))})')
    return None


def apply_scheduling(node: Node) -> None:
    """Give the calling thread the node's realtime_priority and cpu_affinity.

    Where the OS refuses (no CAP_SYS_NICE, no rtprio limit), warn and carry on: nothing
    here needs root.
    """
    priority = node.get_parameter('realtime_priority').value
    cpus = _cpu_list(node.get_parameter('cpu_affinity').value)
    current = threading.current_thread()
    thread = 'executor thread' if current is threading.main_thread() else f'{current.name} thread'
    if priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError as exc:
            node.get_logger().warn(f'realtime_priority {priority} ({thread}): not '
                                   f'permitted ({exc.strerror}); the normal scheduler is used '
                                   '(needs CAP_SYS_NICE or `ulimit -r`)')
        else:
            node.get_logger().info(f'{thread}: SCHED_FIFO priority {priority}')
    if cpus:
        try:
            os.sched_setaffinity(0, cpus)
        except OSError as exc:
            node.get_logger().warn(f'cpu_affinity {sorted(cpus)} ({thread}): '
                                   f'refused ({exc.strerror}); any CPU is used')
        else:
            node.get_logger().info(f'{thread}: CPUs {sorted(cpus)}')


def declare_parameters(node: Node, specs: dict[str, tuple],
                       validate: Callable[[dict], str | None]) -> None:
    """Declare parameters {name: (default, description[, read_only][, Range])} and a callback.

    A Range goes into the descriptor (rclpy refuses values outside it, naming the parameter,
    and `ros2 param describe` shows it); validate still checks everything else.

    validate receives every parameter value as it would be after the change and returns an
    error text (rejecting the change) or None. A set of a wrong type or of an unknown name is
    refused with the parameter's name; for the latter the node must be created with
    allow_undeclared_parameters=True (else rclpy refuses it first, without naming it).
    The scheduling parameters (SCHEDULING_SPECS) are declared and checked with them.
    """
    specs = {**specs, **SCHEDULING_SPECS}

    limits = {name: extra for name, spec in specs.items() for extra in spec[2:]
              if isinstance(extra, Range)}

    def check(values: dict) -> str | None:
        # the ranges first (an integer set on a double passes rclpy's descriptor check)
        for name, limit in limits.items():
            error = limit.error(name, values[name])
            if error:
                return error
        return validate(values) or _scheduling_error(values)
    types = {}
    for name, spec in specs.items():
        default, description = spec[0], spec[1]
        read_only = any(extra is True for extra in spec[2:])
        types[name] = _TYPES.get(type(default), ParameterType.PARAMETER_STRING_ARRAY)
        if node.has_parameter(name):
            # declared ahead by the node because other defaults depend on it (the plant's
            # profile); it keeps that declaration and is checked below like the rest
            continue
        # Types are checked in on_set below, so that a refusal names the parameter (rclpy's
        # own check does not); dynamic typing only turns rclpy's check off.
        descriptor = ParameterDescriptor(
            name=name, type=types[name], description=description, dynamic_typing=True,
            read_only=bool(read_only),
            **(limits[name].descriptor_fields(types[name]) if name in limits else {}))
        if name in limits:  # rclpy would refuse a start-up value outside it with an exception
            _check_start_value(node, name, limits[name])
        node.declare_parameter(name, default, descriptor)

    def on_set(parameters):
        proposed = {name: node.get_parameter(name).value for name in specs}
        for parameter in parameters:
            error = _type_error(node, parameter, types)
            if error:
                return SetParametersResult(successful=False, reason=error)
            if parameter.name in specs:
                proposed[parameter.name] = parameter.value
        error = check(proposed)
        return SetParametersResult(successful=error is None, reason=error or '')

    node.add_on_set_parameters_callback(on_set)
    for name in specs:  # start-up values (params files, --ros-args -p) pass the same check
        error = _type_error(node, node.get_parameter(name), types)
        if error:
            raise ValueError(f'{node.get_name()}: invalid parameters: {error}')
    initial_error = check({name: node.get_parameter(name).value for name in specs})
    if initial_error:
        raise ValueError(f'{node.get_name()}: invalid parameters: {initial_error}')


def _check_start_value(node: Node, name: str, limits: Range) -> None:
    override = getattr(node, '_parameter_overrides', {}).get(name)  # params file, -p
    error = limits.error(name, getattr(override, 'value', None))
    if error:
        raise ValueError(f'{node.get_name()}: invalid parameters: {error}')


_TYPE_NAMES = {ParameterType.PARAMETER_BOOL: 'a bool', ParameterType.PARAMETER_INTEGER:
               'an integer', ParameterType.PARAMETER_DOUBLE: 'a double',
               ParameterType.PARAMETER_STRING: 'a string',
               ParameterType.PARAMETER_STRING_ARRAY: 'a string array'}


def _type_error(node: Node, parameter, types: dict) -> str | None:
    """Why a set of parameter is refused before its value is looked at, naming it."""
    name, kind = parameter.name, parameter.type_.value
    if name not in types:
        if node.has_parameter(name):  # rclpy's own (use_sim_time, ...): rclpy checks them
            return None
        return (f'{name}: no such parameter on {node.get_fully_qualified_name()} '
                f'(ros2 param list shows them)')
    if kind == ParameterType.PARAMETER_NOT_SET:
        return f'{name}: cannot be unset'
    expected = types[name]
    if kind == expected or (expected == ParameterType.PARAMETER_DOUBLE and
                            kind == ParameterType.PARAMETER_INTEGER):
        return None
    got = _TYPE_NAMES.get(kind, f'type {kind}')
    return f'{name}: must be {_TYPE_NAMES[expected]}, got {got} ({parameter.value!r})'


def parameter_values(node: Node, names) -> dict:
    """Current values of the named parameters."""
    return {name: node.get_parameter(name).value for name in names}


def stamp_from_seconds(seconds: float) -> Time:
    """builtin_interfaces/Time for a time in seconds."""
    nanoseconds = int(round(seconds * 1e9))
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def seconds_from_stamp(stamp: Time) -> float:
    """Seconds of a builtin_interfaces/Time."""
    return stamp.sec + stamp.nanosec * 1e-9


def use_fastdds_profiles() -> None:
    """Point Fast DDS at config/fastdds_profiles.xml, before rclpy.init.

    Unless a profiles file is chosen already: services then wait up to 5 s, not 100 ms, for
    a new caller's response reader before giving its answer up.
    """
    if 'FASTRTPS_DEFAULT_PROFILES_FILE' not in os.environ and \
            'FASTDDS_DEFAULT_PROFILES_FILE' not in os.environ:
        profiles = find_data('config/fastdds_profiles.xml')
        os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profiles)


def _rcl_reason(exc: RCLError) -> str:
    text = re.sub(r',? at /[^,\s]+', '', str(exc)).removeprefix('failed to initialize rcl: ')
    if 'params file' in text:
        text += (' (a ROS parameter file starts with the node name, then ros__parameters:, '
                 'as config/<node>.yaml; the files in config/data/ are no parameter files: '
                 'pass them by their *_file parameter)')
    return text


def _share_one_cpu_for_teardown() -> None:
    """Run the teardown on one CPU at normal priority: a workaround for Fast DDS #6513.

    Deleting the DDS participant (the last node's destroy) waits in
    DomainParticipant::set_listener(nullptr) for any discovery callback in flight, and with
    its infinite timeout that wait busy-spins on the participant's mutex. A callback that
    must take that mutex to finish (other nodes leaving at the same moment, as under
    `ros2 launch` Ctrl-C) then loses it to the spinner on another CPU nearly every time: a CI
    run saw the driver spin there until launch killed it. On one CPU the woken callback
    thread preempts the spinner while the mutex is free. A SCHED_FIFO executor thread
    (realtime_priority) would never be preempted, so it goes back to the normal scheduler.
    """
    try:
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        # the CPU this thread is on (field 39 of its stat): the nodes of a launch stay spread
        with open('/proc/thread-self/stat') as stat:
            cpu = {int(stat.read().rsplit(')', 1)[1].split()[36])}
        for tid in os.listdir('/proc/self/task'):
            try:
                os.sched_setaffinity(int(tid), cpu)
            except OSError:  # a thread that has just ended
                pass
    except (OSError, ValueError, IndexError):  # not Linux: the teardown as it is
        pass


def _freeze_start_up_objects() -> None:
    """Leave everything alive after start-up out of later garbage collections.

    The imports and the nodes are about 40 000 objects that live as long as the process; a
    full collection scanned them all, 20-90 ms measured in the nodes here: tens of missed
    samples on the 1 kHz path.
    """
    gc.collect()
    gc.freeze()


def run_node(factory: Callable[[], Node], args=None) -> None:
    """Init, spin until Ctrl-C or shutdown, clean up: the Jazzy main() idiom (one node)."""
    run_nodes([factory], args)


def run_nodes(factories: list[Callable[[], Node]], args=None) -> None:
    """run_node for several nodes in one process and one executor (composition).

    SIGINT and SIGTERM only ask the spin loop to stop; the loop's thread then destroys the
    nodes and shuts rclpy down. rclpy's own handler shuts the context down from its signal
    thread while the executor may be taking a message, which failed one shutdown in about
    thirty with the events executor (a take error, a double shutdown, or a hang).
    """
    # Installed before rclpy.init: a signal from here on stops the process through the same
    # clean path, also while the nodes are still being created. The event is the one the
    # entry point's handler set during the imports: a Ctrl-C then stops before rclpy starts.
    stop = STOP
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    if stop.is_set():
        return
    use_fastdds_profiles()
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:  # a bad --params-file or remap: rcl's reason, in one line
        print(f'error: {_rcl_reason(exc)}', flush=True)
        raise SystemExit(2) from None
    nodes = []
    executor = None
    try:
        try:
            for factory in factories:
                if stop.is_set():
                    break
                nodes.append(factory())
        except ValueError as exc:  # invalid parameters at start: one clear line, no traceback
            print(f'error: {exc}', flush=True)
            raise SystemExit(2) from None
        # The events executor dispatches callbacks in C++: about 1.5x the lockstep rate of
        # the default executor. Its spin() busy-waits in this rclpy (7.1.6); spin_once does
        # not, and returning every 0.1 s lets the signal handler run.
        executor = EventsExecutor()
        for node in nodes:
            executor.add_node(node)
            if node.has_parameter('realtime_priority'):
                apply_scheduling(node)
        _freeze_start_up_objects()
        while rclpy.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        # A node that cannot finish its teardown (a DDS call that never returns) prints every
        # thread's stack and leaves with code 1 before launch escalates to SIGTERM (5 s) and
        # SIGKILL: a CI run once lost the driver that way with nothing to show why.
        faulthandler.dump_traceback_later(TEARDOWN_LIMIT_S, exit=True)
        _share_one_cpu_for_teardown()
        # The executor lets go of the nodes' entities first (the rclpy examples' order): the
        # nodes hold it (node.executor), so left to the garbage collector its teardown ran
        # at some later moment, possibly during interpreter exit, after rclpy had shut down.
        if executor is not None:
            executor.shutdown()
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
        # The DDS participant has left (with the last node). What remains is the
        # interpreter's exit, 0.3 s idle here, but once over 4 s under two CPU burners in a
        # launch test: the stack then showed no Python frame, and code 1 made a clean stop a
        # death. A stuck exit is left to launch's SIGKILL.
        faulthandler.cancel_dump_traceback_later()
