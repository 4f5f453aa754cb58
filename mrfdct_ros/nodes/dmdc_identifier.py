"""DMDc identifier node: models from bags and captures (`ros2 run mrfdct_ros dmdc_identifier`).

Action identify (Identify): bag paths + a model spec (YAML: a spec name from the node's
spec_file, or a full spec mapping, plus optional `fields`, `hold_out` bags, `time_source`)
-> the model, its metrics and file; progress feedback; cancellable (while reading, at the
next chunk, and between stages). The work runs in a worker thread, so captures keep
recording and cancel requests are heard meanwhile.
Accepted models are written to model_directory and published on models (StateSpaceModel,
transient-local); unstable models or a held-out fit below min_fit_percent are refused with
the reason in the result. Services start_capture / stop_capture record topics to an MCAP
bag (raw CDR as received, definitions embedded) so "record, then identify" works without
`ros2 bag`; a capture is closed on shutdown so it stays readable.
"""

from __future__ import annotations

import os
import threading
import time
import warnings
from pathlib import Path

import yaml
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mrfdct_interfaces.action import Identify
from mrfdct_interfaces.msg import ModelFit, StateSpaceModel
from mrfdct_interfaces.srv import StartCapture, StopCapture
from rclpy.action import ActionServer, CancelResponse
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future

from mrfdct_ros.bags.capture import CaptureWindow, RecentIndices, SampleHoles
from mrfdct_ros.bags.cdr_layout import header_sample_index
from mrfdct_ros.bags.reader import BagError, segments_from_bags
from mrfdct_ros.bags.typestore import make_typestore
from mrfdct_ros.bags.writer import BagWriter
from mrfdct_ros.ident import IdentificationError, ModelSpec, fit_model
from mrfdct_ros.ident.model_msg import model_to_msg
from mrfdct_ros.ident.spec import load_specs
from mrfdct_ros.ident.store import SegmentStore
from mrfdct_ros.nodes.common import (
    LATCHED_QOS,
    Range,
    declare_parameters,
    parameter_values,
    run_node,
)
from mrfdct_ros.paths import find_data

__all__ = ['DmdcIdentifierNode', 'main']

# Longest wait in start_capture for the topics' publishers to match the new subscriptions, s
_CAPTURE_MATCH_WAIT_S = 10.0
# stop_capture's wait for its until_sample_index (a held bench's last messages are in flight).
# Longer than two of Fast DDS's periodic heartbeats (3 s): a held bench sends nothing more, so
# a lost last message is resent only after the writer's next heartbeat (a CI run's bag ended
# a few samples short after a 2 s wait).
_CAPTURE_STOP_WAIT_S = 8.0
# Seconds of a 1 kHz bench while the node is busy (a capture must not drop); Fast DDS caps
# a reader's history at 5000 samples by default (max_samples), so deeper would not hold more.
CAPTURE_QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
CAPTURE_LATE_JOINER_QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE,
                                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


class _Cancelled(Exception):
    """The goal was cancelled (or the node is stopping) while its bags were read."""


def _parameter_specs() -> dict[str, tuple]:
    return {
        'data_directory': ('', 'folder that relative paths are taken from: capture bag_path, '
                               'goal bag_paths, hold_out and output_directory, '
                               'model_directory, work_directory; made if missing; empty: the '
                               "node's working directory (under ros2 launch, the shell's)",
                           True),
        'model_directory': ('models', 'where accepted models are written'),
        'spec_file': ('', 'named model specs; empty: '
                          'share/mrfdct_ros/config/data/model_specs.yaml'),
        'min_fit_percent': (50.0, 'refuse a model whose held-out free-run fit is below, %',
                            Range(0.0, 100.0)),
        'capture_topics': (['/bench/measurement'], 'topics recorded when a capture names none'),
        'capture_compression': ('zstd', "MCAP chunk compression of captures: 'zstd' or 'none'"),
        'capture_flush_period_s': (0.5, 'a capture closes its open chunk and hands it to the '
                                   'operating system at least this often, so a killed node '
                                   'loses at most this much (0.05..1), s', True,
                                   Range(0.05, 1.0)),
        'work_directory': ('', 'folder for resampled data while identifying (8 bytes per '
                               'sample and channel, removed after); empty: system temp'),
        'diagnostics_period_s': (1.0, 'period of /diagnostics (the running capture and its '
                                 'messages per topic), 0.05..60 s', True,
                                 Range(0.05, 60.0)),
    }


def _validate(values: dict) -> str | None:
    if values['capture_compression'] not in ('zstd', 'none'):
        return f"capture_compression: {values['capture_compression']!r} is not 'zstd' or 'none'"
    data = _data_directory(values)
    if data.exists() and not data.is_dir():
        return f'data_directory: {data} is not a folder'
    if values['work_directory'] and data.is_dir() and \
            not (data / Path(values['work_directory']).expanduser()).is_dir():
        return f"work_directory: {values['work_directory']!r} is not a folder (in {data})"
    return None


def _data_directory(values: dict) -> Path:
    return Path(values['data_directory'] or os.getcwd()).expanduser().resolve()


class DmdcIdentifierNode(Node):
    """Identification from bags, and capture of live topics into bags."""

    def __init__(self, **node_options):
        """Declare parameters, load the spec file, create the action and services."""
        super().__init__('dmdc_identifier', allow_undeclared_parameters=True, **node_options)
        self._specs = _parameter_specs()
        declare_parameters(self, self._specs, _validate)
        self.values = parameter_values(self, self._specs)
        self.data_directory = _data_directory(self.values)
        try:
            self.data_directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ValueError(f'data_directory: cannot make {self.data_directory} '
                             f'({exc.strerror})') from None
        spec_file = self.values['spec_file'] or str(find_data('config/data/model_specs.yaml'))
        try:
            self.named_specs = load_specs(spec_file)
        except IdentificationError as exc:
            raise ValueError(str(exc)) from None
        self.typestore = make_typestore()
        self.capture: BagWriter | None = None
        self.capture_subs = []
        self.capture_counts: dict[str, int] = {}  # topic -> messages written
        # indexed topic -> what was written of it: the highest sample, the missing ones
        self.capture_indexed: dict[str, SampleHoles] = {}
        self.workers: set[threading.Thread] = set()
        self.stopping = threading.Event()
        self.models_pub = self.create_publisher(StateSpaceModel, 'models', LATCHED_QOS)
        self.action = ActionServer(self, Identify, 'identify', execute_callback=self._identify,
                                   cancel_callback=lambda _: CancelResponse.ACCEPT)
        self.create_service(StartCapture, 'start_capture', self._on_start_capture)
        self.create_service(StopCapture, 'stop_capture', self._on_stop_capture)
        # a capture's chunks are closed on time even when its topics fall silent
        self.create_timer(self.values['capture_flush_period_s'] / 2, self._flush_capture)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(self.values['diagnostics_period_s'], self._publish_diagnostics)
        self.get_logger().info(f'identifier ready: {len(self.named_specs)} specs from '
                               f'{spec_file}, data directory {self.data_directory}, models to '
                               f"{self.data_path(self.values['model_directory'])}")

    def data_path(self, path: str | Path) -> Path:
        """path, relative ones taken from data_directory."""
        return self.data_directory / Path(path).expanduser()  # an absolute path stays

    def destroy_node(self):
        """Close a running capture first, so the bag stays readable; stop identifications."""
        self._close_capture()
        self.stopping.set()
        for worker in list(self.workers):
            worker.join(timeout=10.0)  # a read stops at its next chunk; a fit takes seconds
        return super().destroy_node()

    # --- identification ------------------------------------------------------------------

    def _spec(self, text: str) -> tuple[ModelSpec, dict]:
        try:
            request = yaml.safe_load(text) or {}
        except yaml.YAMLError as exc:
            raise IdentificationError(f'spec_yaml: not valid YAML ({exc})') from None
        if isinstance(request, str):
            request = {'spec': request}
        if not isinstance(request, dict) or 'spec' not in request:
            raise IdentificationError("spec_yaml: expected 'spec: NAME' or 'spec: {...}' "
                                      '(optional fields, hold_out, time_source)')
        spec = request['spec']
        if isinstance(spec, str):
            if spec not in self.named_specs:
                raise IdentificationError(f'no spec {spec!r}; known: {sorted(self.named_specs)}')
            spec = self.named_specs[spec]
        else:
            spec = ModelSpec.from_dict(spec)
        return spec, request

    async def _identify(self, goal_handle):
        """Run the identification in a worker thread; the executor stays free meanwhile.

        So a cancel request reaches the goal while its bags are read (the read stops at the
        next chunk), captures keep recording, and other goals are accepted.
        """
        done = Future()
        worker = threading.Thread(target=self._work, args=(goal_handle, done),
                                  name='identify', daemon=True)
        self.workers.add(worker)
        worker.start()
        try:
            kind, payload = await done
        finally:
            self.workers.discard(worker)
        result = Identify.Result()
        if kind == 'cancelled':
            goal_handle.canceled()
            result.message = payload
            return result
        if kind == 'refused':
            goal_handle.abort()
            result.success, result.message = False, payload
            self.get_logger().warn(f'identification refused: {payload}')
            return result
        model, path = payload
        message = model_to_msg(model, StateSpaceModel, ModelFit, Time)
        message.header.stamp = self.get_clock().now().to_msg()
        self.models_pub.publish(message)
        goal_handle.succeed()
        result.success = True
        result.message = f'identified {model.model_id}'
        result.model_ids, result.model_paths, result.models = [model.model_id], [str(path)], \
            [message]
        self.get_logger().info(f'{result.message} -> {path}')
        return result

    def _work(self, goal_handle, done: Future) -> None:
        """Worker thread: done gets ('ok', (model, path)), ('cancelled' | 'refused', why)."""
        try:
            done.set_result(self._identify_blocking(goal_handle))
        except Exception as exc:  # noqa: BLE001  (a bug must still end the goal)
            self.get_logger().error(f'identification failed: {exc!r}')
            done.set_result(('refused', f'internal error: {exc!r}'))

    def _identify_blocking(self, goal_handle):
        goal = goal_handle.request

        # messages read so far, over every training and held-out bag (progress counts per
        # bag): it never drops back, neither at the next bag nor in a later stage
        count = {'done': 0, 'this_bag': 0}

        def feedback(stage, progress):
            goal_handle.publish_feedback(Identify.Feedback(
                stage=stage, progress=progress,
                messages_read=count['done'] + count['this_bag']))

        def reading(read, total):  # the read is the first half of the work
            if goal_handle.is_cancel_requested or self.stopping.is_set():
                raise _Cancelled('cancelled while reading')
            count['this_bag'] = read
            feedback('reading', 0.5 * read / max(total, 1))
            if read >= total:  # the bag is read: the next one counts on from here
                count['done'], count['this_bag'] = count['done'] + read, 0

        try:
            spec, request = self._spec(goal.spec_yaml)
            fields = spec.field_paths()
            fields.update(request.get('fields', {}))
            time_source = request.get('time_source', 'header')
            feedback('reading', 0.1)
            work = self.values['work_directory']
            with SegmentStore(self.data_path(work) if work else None) as store:
                outcome = self._fit(goal_handle, spec, request, fields, time_source, store,
                                    reading, feedback)
            if isinstance(outcome, str):
                return 'cancelled', outcome
            feedback('writing', 0.9)
            directory = self.data_path(goal.output_directory or self.values['model_directory'])
            return 'ok', (outcome, outcome.save(directory / f'{outcome.model_id}.yaml'))
        except _Cancelled as exc:
            return 'cancelled', str(exc)
        except (IdentificationError, BagError, FileNotFoundError) as exc:
            return 'refused', str(exc)

    def _fit(self, goal_handle, spec, request, fields, time_source, store, reading, feedback):
        """Resample the bags into the store, fit and validate: the model, or why not."""
        goal = goal_handle.request
        train = segments_from_bags([self.data_path(p) for p in goal.bag_paths], fields, spec.dt_s,
                                   time_source, spec.max_gap_factor, progress=reading,
                                   store=store)
        hold_out = [self.data_path(p) for p in request.get('hold_out', [])]
        validate = segments_from_bags(hold_out, fields, spec.dt_s, time_source,
                                      spec.max_gap_factor, progress=reading,
                                      store=store) \
            if hold_out else []
        for segment in validate:
            segment.held_out = True
        if goal_handle.is_cancel_requested:
            return 'cancelled before fitting'
        feedback('fitting', 0.5)
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            model = fit_model(spec, train, validate, provenance={
                'source_bags': [str(self.data_path(p)) for p in goal.bag_paths] +
                               [str(p) for p in hold_out],
                'source_topics': [f'{c}={p}' for c, p in fields.items()],
                'window_start_s': min(s.t0_s for s in train),
                'window_end_s': max(s.t0_s + len(s) * s.dt_s for s in train)})
        feedback('validating', 0.8)
        low = [f for f in model.fits if f['held_out'] and
               f['fit_percent'] < self.values['min_fit_percent']]
        if low:
            raise IdentificationError(
                f"held-out fit {low[0]['fit_percent']:.2f} % on {low[0]['segment']} is "
                f"below min_fit_percent {self.values['min_fit_percent']}")
        if goal_handle.is_cancel_requested:
            return 'cancelled before writing'
        return model

    # --- capture -------------------------------------------------------------------------

    def _on_start_capture(self, request, response):
        response.success = False
        if self.capture is not None:
            response.message = f'a capture is running: {self.capture.path}'
            return response
        topics = list(request.topics) or list(self.values['capture_topics'])
        known = dict(self.get_topic_names_and_types())
        missing = [t for t in topics if t not in known]
        if missing:
            response.message = f'topics not on the graph yet: {missing}'
            return response
        try:
            window = CaptureWindow(request.first_sample_index, request.last_sample_index)
        except ValueError as exc:
            response.message = f'capture to {request.bag_path}: {exc}'
            return response
        try:
            bag = self.data_path(request.bag_path).resolve()
            bag.parent.mkdir(parents=True, exist_ok=True)
            self.capture = BagWriter(bag, self.typestore,
                                     self.values['capture_compression'],
                                     flush_period_s=self.values['capture_flush_period_s'])
            self.capture.__enter__()
        except (FileExistsError, OSError) as exc:
            self.capture, response.message = None, str(exc)
            return response
        self.capture_counts = dict.fromkeys(topics, 0)
        # A node that has just started may know a topic from its subscribers only: its
        # publishers' QoS would then be unknown (a late joiner's history lost) and there would
        # be nothing to wait for. A fresh-clone run lost 169 samples so.
        silent = self._wait_until(lambda: [t for t in topics if not self.count_publishers(t)])
        for topic in topics:
            ros_type = known[topic][0]                     # e.g. mrfdct_interfaces/msg/X
            package, _, name = ros_type.split('/')
            module = __import__(f'{package}.msg', fromlist=[name])
            msg_type = getattr(module, name)
            indexed = list(msg_type.get_fields_and_field_types())[:2] == ['header',
                                                                           'sample_index']
            self.capture_subs.append(self.create_subscription(
                msg_type, topic, self._recorder(topic, ros_type, window if indexed else None),
                self._capture_qos(topic, indexed and window.first > 0), raw=True))
        unmatched = self._wait_until(lambda: [
            t for t, sub in zip(topics, self.capture_subs, strict=True)
            if sub.get_publisher_count() < self.count_publishers(t)])
        response.success = True
        response.bag_path = str(self.capture.path)
        response.message = f'recording {topics}' + (f', samples {window}' if window else '') + (
            f'; not yet matched by every publisher of {unmatched}' if unmatched else '') + (
            f'; no publisher yet of {silent}: recorded from when one appears' if silent else '')
        self.get_logger().info(f'capture to {self.capture.path}: {response.message}')
        return response

    def _capture_qos(self, topic: str, windowed: bool) -> QoSProfile:
        """The QoS of a capture subscription on topic.

        Transient-local where the window starts at a sample and every publisher keeps a
        history: the samples sent before the match are then delivered, and the window keeps
        those it asked for. Volatile otherwise (compatible with any publisher).
        """
        publishers = self.get_publishers_info_by_topic(topic)
        if windowed and publishers and all(
                p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers):
            return CAPTURE_LATE_JOINER_QOS
        return CAPTURE_QOS

    def _wait_until(self, short_of) -> list[str]:
        """Until short_of() (topics still waiting) is empty, or _CAPTURE_MATCH_WAIT_S; its last.

        Publishers appear on the graph, and match a new subscription, some time after they
        could (over a second on a loaded machine), and what they send before is not
        recorded. DDS discovers and matches on its own threads, so waiting here needs no
        spinning; the reply then says the bag is complete from now on.
        """
        deadline = time.monotonic() + _CAPTURE_MATCH_WAIT_S
        while True:
            short = short_of()
            if not short or time.monotonic() > deadline:
                return short
            time.sleep(0.01)

    def _recorder(self, topic: str, ros_type: str, window: CaptureWindow | None):
        recent = RecentIndices()
        if window is not None:
            written = self.capture_indexed[topic] = SampleHoles()

        def record(raw: bytes):
            if self.capture is None:
                return
            if window is not None:
                index = header_sample_index(raw)
                if not window.contains(index) or not recent.add(index):
                    return
                written.add(index)
            self.capture.write(topic, ros_type, self.get_clock().now().nanoseconds, raw)
            self.capture_counts[topic] += 1
        return record

    def _publish_diagnostics(self) -> None:
        # A publisher matches a new capture subscription some time after start_capture has
        # answered; the counts show when each topic's messages are arriving.
        capture = self.capture
        message = f'capturing to {capture.path}' if capture is not None else 'no capture'
        values = [KeyValue(key='capture_path', value=str(capture.path) if capture else '')]
        values += [KeyValue(key=f'messages {topic}', value=str(count))
                   for topic, count in self.capture_counts.items()]
        status = DiagnosticStatus(level=DiagnosticStatus.OK, message=message, values=values,
                                  name=f'mrfdct_ros: {self.get_name()}',
                                  hardware_id=self.get_fully_qualified_name())
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_pub.publish(array)

    def _flush_capture(self) -> None:
        capture = self.capture
        if capture is not None and \
                time.monotonic() - capture.flushed_at >= capture.flush_period_s:
            capture.flush()

    def _close_capture(self):
        for sub in self.capture_subs:
            self._drain(sub)
            self.destroy_subscription(sub)
        self.capture_subs = []
        self.capture_counts = {}
        self.capture_indexed = {}
        capture, self.capture = self.capture, None
        if capture is not None:
            capture.__exit__(None, None, None)
        return capture

    def _drain(self, sub) -> None:
        """Write what the subscription has received but not yet handed to its callback.

        A busy node lags its topics by a few tens of messages; without this, a capture
        stopped right after the last sample of a run would lose them. (The same take the
        executors do, see rclpy.executors.Executor._take_subscription.)
        """
        try:
            with sub.handle:
                while (taken := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
                    sub.callback(taken[0])
        except InvalidHandle:
            pass

    def _wait_for_sample(self, index: int) -> list[str]:
        """Until every sample-indexed topic of the capture has written sample index.

        Bounded by _CAPTURE_STOP_WAIT_S; the topics still short then. DDS keeps receiving
        meanwhile, and the subscriptions are drained here, so no spinning is needed.
        """
        deadline = time.monotonic() + _CAPTURE_STOP_WAIT_S
        while True:
            for sub in self.capture_subs:
                self._drain(sub)
            self._flush_capture()  # the timer that flushes waits for this callback
            short = sorted(t for t, written in self.capture_indexed.items()
                           if written.latest < index)
            if not short or time.monotonic() > deadline:
                return short
            time.sleep(0.002)

    def _on_stop_capture(self, request, response):
        until = int(request.until_sample_index)
        short = self._wait_for_sample(until) if until and self.capture is not None else []
        trackers = self.capture_indexed
        capture = self._close_capture()  # writes what was still queued: the holes after it
        holes = {topic: text for topic, tracker in sorted(trackers.items())
                 if (text := tracker.describe())}
        if capture is None:
            response.success, response.message = False, 'no capture is running'
            return response
        response.success = True
        response.bag_path = str(capture.path)
        response.messages_written = capture.count
        # A hole is a result worth knowing before identification splits the data at it: the
        # recorder fell more than the publishers' history (a second) behind.
        response.message = f'{capture.count} messages in {capture.path}' + (
            f'; {short} had not reached sample {until} after {_CAPTURE_STOP_WAIT_S} s'
            if short else '') + ''.join(f'; {topic}: {text}' for topic, text in holes.items())
        log = self.get_logger().warn if holes else self.get_logger().info
        log(f'capture stopped: {response.message}')
        return response


def main(args=None):
    """Entry point of `ros2 run mrfdct_ros dmdc_identifier`."""
    run_node(DmdcIdentifierNode, args)


if __name__ == '__main__':
    main()
