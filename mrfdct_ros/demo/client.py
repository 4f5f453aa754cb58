"""The demo's own node on the bench graph: records the topics, calls services and actions.

Everything runs on one single-threaded executor spun by spin_until(), so no callback races
the caller.
"""

from __future__ import annotations

import struct
import time
from dataclasses import dataclass

import numpy as np
import rclpy
import yaml
from mrfdct_interfaces.action import Identify, Shift
from mrfdct_interfaces.msg import (
    BenchMeasurement,
    ClutchCurrents,
    GearState,
    ShiftResult,
    TorqueReference,
)
from mrfdct_interfaces.srv import StartCapture, StartScenario, StopCapture
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import ListParameters, SetParameters
from rclpy.action import ActionClient
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile

from mrfdct_ros.bags.cdr_layout import after_header, header_sample_index
from mrfdct_ros.nodes.common import LATCHED_QOS, STREAM_QOS

# The recorder keeps every sample: a deep history rides out a moment of lag in this process.
RECORD_QOS = QoSProfile(history=STREAM_QOS.history, depth=20000,
                        reliability=STREAM_QOS.reliability, durability=STREAM_QOS.durability)

__all__ = ['RECORD_QOS', 'RUN_TAIL_SAMPLES', 'BenchClient', 'DemoError', 'measurement_fields',
           'reference_fields', 'wait_until_server_matched']

# A run is held this many samples after its last one: the bag and the window end past it.
RUN_TAIL_SAMPLES = 20
# a service client not matched after this long is made again (see BenchClient.call)
SERVICE_RETRY_S = 10.0
# how often spinning checks that the nodes are alive (a poll of each process)
HEALTH_PERIOD_S = 0.1

# The three 1 kHz streams are read from their CDR encoding: the fields after the header lie
# at fixed offsets (cdr_layout.after_header). Building Python messages of them was most of
# this process's CPU: a quick demo's client took 67 CPU-s so, 52 reading them raw (one run
# each, idle; the demo's wall time, 250 s, did not change).
# BenchMeasurement: sample_index, the five readings, status
_MEASUREMENT = {order: struct.Struct(order + 'Q5dI') for order in '<>'}
# TorqueReference: sample_index, gear, derivatives_valid, (padding), torque_nm
_REFERENCE = {order: struct.Struct(order + 'QBB6xd') for order in '<>'}


def measurement_fields(raw: bytes) -> tuple[int, float, float, float, int]:
    """(sample_index, clutch1 A, clutch2 A, torque N*m, status) of an encoded BenchMeasurement."""
    order, position = after_header(raw)
    index, clutch1_a, clutch2_a, torque_nm, _, _, status = \
        _MEASUREMENT[order].unpack_from(raw, position)
    return index, clutch1_a, clutch2_a, torque_nm, status


def reference_fields(raw: bytes) -> tuple[int, float, int]:
    """(sample_index, torque N*m, gear) of an encoded TorqueReference."""
    order, position = after_header(raw)
    index, gear, _, torque_nm = _REFERENCE[order].unpack_from(raw, position)
    return index, torque_nm, gear

_PARAMETER_TYPES = {bool: ('bool_value', ParameterType.PARAMETER_BOOL),
                    int: ('integer_value', ParameterType.PARAMETER_INTEGER),
                    float: ('double_value', ParameterType.PARAMETER_DOUBLE),
                    str: ('string_value', ParameterType.PARAMETER_STRING)}


class DemoError(RuntimeError):
    """A step of the demo failed (the text says which and why)."""


def _server_node(node, service_name: str) -> str | None:
    """Fully qualified name of the node in the graph that serves service_name, if seen."""
    for name, namespace in node.get_node_names_and_namespaces():
        try:
            services = node.get_service_names_and_types_by_node(name, namespace)
        except Exception:  # noqa: BLE001 (a node that left the graph meanwhile)
            continue
        if any(service == service_name for service, _ in services):
            return f"{namespace.rstrip('/')}/{name}"
    return None


def wait_until_server_matched(node, service_name: str, spin_until, timeout_s: float = 30.0,
                              attempt_s: float = 1.0) -> bool:
    """Wait until the process serving service_name has matched node's existing clients.

    A client sees a new server as ready before the server has matched the client's response
    reader; a request sent then is served, but rmw_fastrtps drops its response after 100 ms
    ('client will not receive response'), which was seen with a just-started node on a busy
    machine. This node announces its readers in one ordered discovery stream, so a probe
    client made after them, answered by the server node's list_parameters (idempotent, asked
    again until answered), proves the server has matched every reader made before it.
    spin_until(predicate, seconds) spins node's executor and says whether predicate held.
    """
    deadline = time.monotonic() + timeout_s
    server = None
    while server is None:
        server = _server_node(node, service_name)
        if server is None and (time.monotonic() > deadline or
                               spin_until(lambda: False, 0.05)):
            return False
    probe = node.create_client(ListParameters, f'{server}/list_parameters')
    try:
        while time.monotonic() < deadline:
            if not spin_until(probe.service_is_ready, attempt_s):
                continue
            future = probe.call_async(ListParameters.Request(depth=1))
            if spin_until(future.done, attempt_s):
                return True
            probe.remove_pending_request(future)  # dropped: ask again
        return False
    finally:
        node.destroy_client(probe)


@dataclass
class _ServiceClient:
    """A service client, and whether its server is known to have matched it."""

    client: object
    server_matched: bool = False


class BenchClient:
    """Records measurement, torque_reference, gear_state and shift_results; drives the nodes."""

    def __init__(self, context, namespace: str = '/bench'):
        """Create the node in context; namespace is the bench's."""
        self.ns = namespace.rstrip('/')
        self.node = rclpy.create_node('demo_client', context=context)
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.node)
        # sample_index -> (clutch1 A, clutch2 A, torque N*m, status)
        self.measurements: dict[int, tuple] = {}
        self.references: dict[int, tuple] = {}   # sample_index -> (torque N*m, gear)
        self.shift_results: list = []
        self.gear: GearState | None = None
        self.last_index = -1
        self.last_command_index = -1   # of current_command: the commanding node's progress
        # lockstep: the step the plant is held at while this client sets the next run up
        # (plant parameter lockstep_hold_at_index); None: not held (or a realtime plant)
        self.held_at: int | None = None
        self.capture_holes: list[str] = []  # the last stop_capture's 'topic: N samples missing'
        node = self.node
        node.create_subscription(BenchMeasurement, f'{self.ns}/measurement', self._on_measurement,
                                 RECORD_QOS, raw=True)
        node.create_subscription(TorqueReference, f'{self.ns}/torque_reference',
                                 self._on_reference, RECORD_QOS, raw=True)
        node.create_subscription(GearState, f'{self.ns}/gear_state', self._on_gear, LATCHED_QOS)
        node.create_subscription(ClutchCurrents, f'{self.ns}/current_command', self._on_command,
                                 RECORD_QOS, raw=True)
        node.create_subscription(ShiftResult, f'{self.ns}/shift_results',
                                 self.shift_results.append, 50)
        self.identify_client = ActionClient(node, Identify, f'{self.ns}/identify')
        self.shift_client = ActionClient(node, Shift, f'{self.ns}/shift')
        self._clients: dict[str, _ServiceClient] = {}
        self.health = None  # called while spinning; raises DemoError if a node died

    # --- recording -----------------------------------------------------------------------

    def _on_measurement(self, raw: bytes) -> None:
        index, clutch1_a, clutch2_a, torque_nm, status = measurement_fields(raw)
        self.measurements.setdefault(index, (clutch1_a, clutch2_a, torque_nm, status))
        self.last_index = max(self.last_index, index)

    def _on_command(self, raw: bytes) -> None:
        self.last_command_index = max(self.last_command_index, header_sample_index(raw))

    def _on_reference(self, raw: bytes) -> None:
        index, torque_nm, gear = reference_fields(raw)
        self.references.setdefault(index, (torque_nm, gear))

    def _on_gear(self, msg: GearState) -> None:
        self.gear = msg

    def window(self, start: int, stop: int) -> dict[str, np.ndarray]:
        """Recorded samples start <= k < stop that have both a measurement and a reference."""
        index = np.array([k for k in range(start, stop)
                          if k in self.measurements and k in self.references], dtype=int)
        measured = np.array([self.measurements[k] for k in index]).reshape(-1, 4)
        reference = np.array([self.references[k] for k in index]).reshape(-1, 2)
        return {'index': index, 'clutch1_current_a': measured[:, 0],
                'clutch2_current_a': measured[:, 1], 'torque_nm': measured[:, 2],
                'status': measured[:, 3].astype(int), 'reference_nm': reference[:, 0],
                'gear': reference[:, 1].astype(int)}

    # --- spinning ------------------------------------------------------------------------

    def spin_until(self, predicate, timeout_s: float, what: str) -> None:
        """Spin until predicate() holds; DemoError naming `what` after timeout_s."""
        if not self._spun_until(predicate, timeout_s):
            raise DemoError(f'timed out after {timeout_s:.0f} s waiting for {what}')

    def _spun_until(self, predicate, timeout_s: float) -> bool:
        """Spin until predicate() holds (True) or timeout_s has passed (False)."""
        deadline = time.monotonic() + timeout_s
        checked = 0.0
        while not predicate():
            now = time.monotonic()
            if self.health is not None and now - checked >= HEALTH_PERIOD_S:
                self.health()
                checked = now
            if now > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.01)
        return True

    def spin_for(self, seconds: float) -> None:
        """Spin (handle callbacks) for a while."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def wait_for_sample(self, index: int, timeout_s: float, what: str, progress=None) -> None:
        """Spin until the measurement of sample index has arrived (progress(fraction) too)."""
        first = self.last_index

        def reached():
            if progress is not None and index > first:
                progress(min(max((self.last_index - first) / (index - first), 0.0), 1.0))
            return self.last_index >= index
        self.spin_until(reached, timeout_s, what)

    def _future(self, future, timeout_s: float, what: str):
        self.spin_until(future.done, timeout_s, what)
        if future.exception() is not None:
            raise DemoError(f'{what}: {future.exception()}')
        return future.result()

    def call(self, srv_type, name: str, request, timeout_s: float = 30.0):
        """Call service name (relative names are in the bench namespace) and return the reply."""
        name = name if name.startswith('/') else f'{self.ns}/{name}'
        link = self._clients.get(name)
        if link is None:
            link = self._clients[name] = _ServiceClient(self.node.create_client(srv_type, name))
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self.spin_until(link.client.service_is_ready, min(SERVICE_RETRY_S, timeout_s),
                                f'service {name}')
                break
            except DemoError:
                if time.monotonic() + SERVICE_RETRY_S > deadline:
                    raise DemoError(f'timed out after {timeout_s:.0f} s waiting for service '
                                    f'{name}') from None
            # A loaded fresh-clone run once waited 30 s for a plant service that was up;
            # new endpoints are discovered afresh.
            print(f'service {name} not found for {SERVICE_RETRY_S:.0f} s: asking again '
                  'with a new client', flush=True)
            self.node.destroy_client(link.client)
            link = self._clients[name] = _ServiceClient(self.node.create_client(srv_type, name))
        if not link.server_matched:
            if not wait_until_server_matched(self.node, name, self._spun_until,
                                             max(deadline - time.monotonic(), 1.0)):
                raise DemoError(f'timed out after {timeout_s:.0f} s waiting for the server of '
                                f'{name} to match this client')
            link.server_matched = True
        return self._future(link.client.call_async(request), timeout_s, f'service {name}')

    # --- the nodes' interfaces -----------------------------------------------------------

    def set_parameters(self, node_name: str, **values) -> None:
        """Set parameters of a bench node; DemoError with the node's reason if refused."""
        parameters = []
        for name, value in values.items():
            field, kind = _PARAMETER_TYPES[type(value)]
            parameter_value = ParameterValue(type=kind)
            setattr(parameter_value, field, value)
            parameters.append(Parameter(name=name, value=parameter_value))
        reply = self.call(SetParameters, f'{node_name}/set_parameters',
                          SetParameters.Request(parameters=parameters))
        for name, result in zip(values, reply.results, strict=True):
            if not result.successful:
                raise DemoError(f'{node_name}: parameter {name} refused: {result.reason}')

    def wait_for_graph(self, timeout_s: float = 60.0, held_at: int | None = None) -> None:
        """Until the bench advances and both action servers are up (services wait in call).

        held_at: the step the plant was started held at; wait until it settles there.
        """
        # a lockstep plant holds step 0 until a command answers it: advancing means the
        # node that has the currents hears the measurements
        self.spin_until(lambda: self.last_index >= 100, timeout_s, 'the bench to advance')
        if held_at is not None:
            # this client's command subscription may match only after the answer to held_at
            # went by (discovery on a busy machine is slow), so none is asked for here;
            # start() still checks that a run starts right after the hold
            self._settle(held_at, timeout_s, command_index=-1)
        self.spin_until(self.identify_client.server_is_ready, timeout_s, 'the identify action')
        self.spin_until(self.shift_client.server_is_ready, timeout_s, 'the shift action')

    def hold_at(self, index: int, timeout_s: float, what: str, progress=None) -> None:
        """Release a held lockstep plant and hold it again at step index; wait until it is.

        Everything this client does between runs (parameters, starts, captures, shifts)
        then happens at a sample index, not at a wall-clock moment, so runs repeat to the
        bit. Without a hold (realtime) it only waits for the sample.
        """
        if self.held_at is not None:
            self.set_parameters('plant', lockstep_hold_at_index=int(index))
        self.wait_for_sample(index, timeout_s, what, progress)
        if self.held_at is not None:
            self._settle(index, timeout_s)

    def _settle(self, index: int, timeout_s: float, command_index: int | None = None) -> None:
        # held at index: the commanding node has answered it and the scheduler has sent the
        # next reference (it sends it again whenever the plant offers the step again), so
        # whatever starts now starts at index + 1 in every node
        command_index = index if command_index is None else command_index
        try:
            self.spin_until(lambda: self.last_index >= index and self.last_command_index >=
                            command_index and index + 1 in self.references, timeout_s,
                            f'the bench to settle at its hold, sample {index}')
        except DemoError as exc:
            raise DemoError(f'{exc} (latest measurement {self.last_index}, command '
                            f'{self.last_command_index}, reference '
                            f'{max(self.references, default=-1)})') from None
        self.held_at = index

    def start_capture(self, bag_path, topics) -> None:
        """Start recording topics to an MCAP bag through the identifier.

        The identifier replies once every publisher has matched its new subscriptions, so
        the bag misses nothing from then on. Held, the bag starts at the sample after the
        hold (a sample-index window), so it holds the same samples in every run.
        """
        reply = self.call(StartCapture, 'start_capture',
                          StartCapture.Request(bag_path=str(bag_path), topics=list(topics),
                                               first_sample_index=0 if self.held_at is None
                                               else self.held_at + 1))
        if not reply.success:
            raise DemoError(f'capture to {bag_path}: {reply.message}')
        if 'not yet matched' in reply.message or 'no publisher yet' in reply.message:
            raise DemoError(f'capture to {bag_path}: {reply.message}')

    def stop_capture(self) -> int:
        """Close the running capture; the number of messages written.

        Held, the held step's messages are all published, but on a loaded machine some are
        still on their way to the recorder: it waits until it has that sample (the bench is
        held, so waiting changes nothing), or a busy run's bag would end a sample short.
        """
        reply = self.call(StopCapture, 'stop_capture', StopCapture.Request(
            until_sample_index=0 if self.held_at is None else self.held_at))
        if not reply.success:
            raise DemoError(f'stop capture: {reply.message}')
        if 'had not reached' in reply.message:
            raise DemoError(f'stop capture: {reply.message}')
        self.capture_holes = [part for part in reply.message.split('; ')[1:]
                              if ' missing in ' in part]
        return int(reply.messages_written)

    def start(self, service: str, name: str) -> tuple[int, int]:
        """Start a scenario or program; (first sample, number of samples)."""
        reply = self.call(StartScenario, service, StartScenario.Request(scenario=name))
        if not reply.accepted:
            raise DemoError(f'{service} {name}: {reply.message}')
        start = int(reply.start_sample_index)
        if self.held_at is not None and start != self.held_at + 1:
            raise DemoError(f'{service} {name} started at sample {start}, not at '
                            f'{self.held_at + 1} (the bench is held at {self.held_at})')
        return start, int(round(reply.duration_s / 0.001))

    def run(self, service: str, name: str, timeout_s: float, progress=None) -> tuple[int, int]:
        """Start a scenario or program; hold (or wait) RUN_TAIL_SAMPLES after its last one."""
        start, samples = self.start(service, name)
        self.hold_at(start + samples + RUN_TAIL_SAMPLES, timeout_s, f'{name} to finish',
                     progress)
        return start, samples

    def shift(self, target_gear: int, handover_time_s: float, timeout_s: float = 120.0):
        """Shift action to target_gear (cosine profile); its result, then held again."""
        goal = Shift.Goal(target_gear=target_gear, handover_time_s=handover_time_s,
                          profile=Shift.Goal.PROFILE_COSINE)
        handle = self._future(self.shift_client.send_goal_async(goal), 30, 'the shift goal')
        if not handle.accepted:
            raise DemoError(f'shift to gear {target_gear} rejected (see the scheduler log)')
        held = self.held_at
        if held is not None:  # the shift starts at held + 1; hold well after its end
            settled = held + 1 + int(round(handover_time_s / 0.001)) + 500
            self.set_parameters('plant', lockstep_hold_at_index=settled)
        result = self._future(handle.get_result_async(), timeout_s, 'the shift').result
        if not result.success:
            raise DemoError(f'shift to gear {target_gear}: {result.message}')
        if held is not None:
            self.hold_at(settled, timeout_s, f'the shift to gear {target_gear} to settle')
        return result

    def identify(self, bags, spec: str, hold_out, output_directory, timeout_s: float = 600.0):
        """Identify action: spec name, training bags, held-out bags; the action's result."""
        goal = Identify.Goal(bag_paths=[str(b) for b in bags], output_directory=str(
            output_directory), spec_yaml=yaml.safe_dump(
                {'spec': spec, 'hold_out': [str(b) for b in hold_out]}))
        handle = self._future(self.identify_client.send_goal_async(goal), 30,
                              f'the identify goal for {spec}')
        if not handle.accepted:
            raise DemoError(f'identify {spec}: goal rejected (see the identifier log)')
        return self._future(handle.get_result_async(), timeout_s, f'identifying {spec}').result

    def close(self) -> None:
        """Destroy the node and the executor."""
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.executor.shutdown()
