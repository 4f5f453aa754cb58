"""Identifier node over DDS: capture live topics to MCAP, then identify through the action."""

import time

import numpy as np
import pytest
from helpers.bag_messages import slow_bag
from helpers.graph import PATIENT_DRIVER, PATIENT_PLANT, Graph

rclpy = pytest.importorskip('rclpy')
from action_msgs.msg import GoalStatus  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from mrfdct_interfaces.action import Identify  # noqa: E402
from mrfdct_interfaces.msg import BenchMeasurement, ClutchCurrents, StateSpaceModel  # noqa: E402
from mrfdct_interfaces.srv import StartCapture, StopCapture  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402

from mrfdct_ros.bags.reader import read_series, segments_from_bags  # noqa: E402
from mrfdct_ros.demo.client import RECORD_QOS  # noqa: E402
from mrfdct_ros.ident import LinearModel, Segment, fit_model  # noqa: E402
from mrfdct_ros.ident.excitation import excitation_current  # noqa: E402
from mrfdct_ros.ident.spec import load_specs  # noqa: E402
from mrfdct_ros.nodes.common import LATCHED_QOS, STREAM_QOS  # noqa: E402
from mrfdct_ros.nodes.dmdc_identifier import CAPTURE_QOS  # noqa: E402

EXCITATION = excitation_current(8.0, seed=3)
BURST = 4000  # within the capture queue (Fast DDS holds up to 5000 per reader)


def from_identifier(array) -> bool:
    return any(s.hardware_id == '/bench/dmdc_identifier' for s in array.status)


def identify(g, client, bags, spec_yaml, output):
    assert client.wait_for_server(timeout_sec=30), g.logs()
    # the first 'reading' feedback is not lost to a feedback writer yet to match the client
    g.wait_until_matched_by('/diagnostics', DiagnosticArray, 10, accept=from_identifier)
    feedback = []
    future = client.send_goal_async(Identify.Goal(bag_paths=[str(b) for b in bags],
                                                  spec_yaml=spec_yaml,
                                                  output_directory=str(output)),
                                    feedback_callback=feedback.append)
    assert g.spin_until(future.done, 30)
    result = future.result().get_result_async()
    assert g.spin_until(result.done, 120), g.logs()
    return result.result().result, feedback


def missing_samples(bag) -> str:
    """Which excitation samples a bag lacks, as index ranges (a failure's explanation)."""
    (_, index), = read_series(bag, {'k': '/bench/measurement:sample_index'},
                              time_source='log').values()
    absent = np.setdiff1d(np.arange(len(EXCITATION)), index.astype(int))
    runs = np.split(absent, np.flatnonzero(np.diff(absent) > 1) + 1) if absent.size else []
    return (f'{bag}: {len(index)} messages, {absent.size} samples missing: ' +
            ', '.join(f'{r[0]}..{r[-1]}' for r in runs[:10]))


def test_capture_then_identify_equals_identifying_the_same_data(ros_env, tmp_path):
    g = Graph(ros_env, tmp_path)
    try:
        # This process is the controller and keeps every sample it is sent: the plant waits
        # for each answer however long this process stalls (the driver never takes over).
        measured, newest = {}, [0]

        def on_measurement(m):
            measured.setdefault(m.sample_index, m)
            newest[0] = max(newest[0], m.sample_index)  # the wait below runs per callback
        g.node.create_subscription(BenchMeasurement, '/bench/measurement', on_measurement,
                                   RECORD_QOS)
        models = []
        g.node.create_subscription(StateSpaceModel, '/bench/models', models.append,
                                   LATCHED_QOS)
        pub = g.node.create_publisher(ClutchCurrents, '/bench/current_command', STREAM_QOS)
        g.start('plant', 'plant', params_files=['plant.yaml'], params=PATIENT_PLANT)
        g.start('driver', 'driver', params_files=['driver.yaml'], params=PATIENT_DRIVER)
        g.start('identifier', 'dmdc_identifier', params={'model_directory': tmp_path / 'm',
                                                         'diagnostics_period_s': 0.1})
        captured = {}
        g.node.create_subscription(DiagnosticArray, '/diagnostics', lambda a: captured.update(
            {v.key: v.value for s in a.status if s.name == 'mrfdct_ros: dmdc_identifier'
             for v in s.values}), 10)
        assert g.spin_until(lambda: pub.get_subscription_count() > 0 and
                            g.node.count_publishers('/bench/measurement') > 0, 30), g.logs()
        capture = g.call(g.node.create_client(StartCapture, '/bench/start_capture'),
                       StartCapture.Request(bag_path=str(tmp_path / 'capture'),
                                            topics=['/bench/measurement']))
        assert capture.success, capture.message
        # The driver matches the recorder some time after start_capture answers (over a
        # second under load), and the bag starts there. The plant offers its waiting first
        # step again every 0.5 s, so the recorder's first message says it is matched.
        assert g.spin_until(lambda: int(captured.get('messages /bench/measurement', 0)) > 0,
                            30), g.logs()
        # drive the excitation in lockstep: one command per measurement
        def answer(msg):
            k = msg.sample_index
            if k < len(EXCITATION):
                pub.publish(ClutchCurrents(sample_index=k, clutch1_current_a=EXCITATION[k]))
        g.node.create_subscription(BenchMeasurement, '/bench/measurement', answer, RECORD_QOS)
        assert g.spin_until(lambda: newest[0] >= len(EXCITATION) - 1, 120)
        g.spin_until(lambda: False, 1.0)
        stop = g.call(g.node.create_client(StopCapture, '/bench/stop_capture'),
                    StopCapture.Request())
        assert stop.success, stop.message
        assert stop.messages_written >= len(EXCITATION), missing_samples(stop.bag_path)
        # identify through the action from the captured bag
        result, feedback = identify(g, ActionClient(g.node, Identify, '/bench/identify'),
                                    [stop.bag_path], 'spec: gear1_forward_best', tmp_path / 'm')
        assert result.success, result.message
        stages = [f.feedback.stage for f in feedback]
        assert [s for k, s in enumerate(stages) if k == 0 or s != stages[k - 1]][:2] == \
            ['reading', 'fitting']
        read = [f.feedback.messages_read for f in feedback if f.feedback.stage == 'reading']
        assert read[-1] >= len(EXCITATION) and read == sorted(read)  # messages read so far
        # #13 item 10: the count stays in the later stages (it dropped back to 0)
        every = [f.feedback.messages_read for f in feedback]
        assert every == sorted(every) and every[-1] == read[-1], every
        assert g.spin_until(lambda: models, 10) and models[-1].model_id == result.model_ids[0]
        from_action = LinearModel.load(result.model_paths[0])
        # the same samples straight from the subscription give the same model
        spec = load_specs('config/data/model_specs.yaml')['gear1_forward_best']
        (segment,) = segments_from_bags(stop.bag_path, {
            c: f'/bench/measurement:{c}' for c in ('output_torque_nm', 'clutch1_current_a')},
            spec.dt_s)
        k0 = int(round(segment.t0_s / spec.dt_s))
        steps = range(k0, k0 + len(segment))
        # the bag may end a little after what this process has taken so far
        assert g.spin_until(lambda: all(k in measured for k in steps), 30)
        direct = Segment('direct', spec.dt_s, {
            'output_torque_nm': [measured[k].output_torque_nm for k in steps],
            'clutch1_current_a': [measured[k].clutch1_current_a for k in steps]})
        reference = fit_model(spec, [direct])
        assert np.allclose(from_action.a, reference.a, rtol=1e-9)
        assert np.allclose(from_action.b, reference.b, rtol=1e-9)
        # a refusal comes back with its reason and writes nothing
        result, _ = identify(g, ActionClient(g.node, Identify, '/bench/identify'),
                             [stop.bag_path], 'spec: nope', tmp_path / 'refused')
        assert not result.success and "no spec 'nope'" in result.message
        assert not (tmp_path / 'refused').exists()
    finally:
        g.close()


def test_a_goal_is_cancelled_while_its_bag_is_read(ros_env, tmp_path):
    slow_bag(tmp_path / 'slow')
    (tmp_path / 'work').mkdir()
    g = Graph(ros_env, tmp_path)
    try:
        g.start('identifier', 'dmdc_identifier', params={'model_directory': tmp_path / 'm',
                                                         'work_directory': tmp_path / 'work'})
        client = ActionClient(g.node, Identify, '/bench/identify')
        assert client.wait_for_server(timeout_sec=30), g.logs()
        feedback = []
        spec_yaml = ('spec: gear1_forward_paper\ntime_source: log\nfields: '
                     '{clutch1_current_a: "/temperature:temperature", '
                     'output_torque_nm: "/temperature:variance"}')
        future = client.send_goal_async(Identify.Goal(
            bag_paths=[str(tmp_path / 'slow')], spec_yaml=spec_yaml,
            output_directory=str(tmp_path / 'out')), feedback_callback=feedback.append)
        assert g.spin_until(future.done, 30)
        handle = future.result()
        assert g.spin_until(lambda: any(f.feedback.messages_read for f in feedback), 30)
        assert [p.name[:16] for p in (tmp_path / 'work').iterdir()] == ['mrfdct-segments-']
        # The executor is free while the worker reads: a service answers at once.
        started = time.monotonic()
        answer = g.call(g.node.create_client(StopCapture, '/bench/stop_capture'),
                        StopCapture.Request(), timeout=5.0)
        assert not answer.success and time.monotonic() - started < 2.0
        cancelled_at = time.monotonic()
        handle.cancel_goal_async()
        result = handle.get_result_async()
        assert g.spin_until(result.done, 30), g.logs()
        assert result.result().status == GoalStatus.STATUS_CANCELED
        assert result.result().result.message == 'cancelled while reading'
        assert time.monotonic() - cancelled_at < 5.0
        read = [f.feedback.messages_read for f in feedback]
        assert 0 < read[-1] < 300_000
        assert not (tmp_path / 'out').exists()
        assert list((tmp_path / 'work').iterdir()) == []  # the resampled data are removed
    finally:
        g.close()


def unspun_identifier(g, topic, context=None, **params):
    """An identifier node in this process, never spun, once it sees topic on the graph."""
    from rclpy.parameter import Parameter

    from mrfdct_ros.nodes.dmdc_identifier import DmdcIdentifierNode

    node = DmdcIdentifierNode(context=context or g.context, parameter_overrides=[
        Parameter(name, value=value) for name, value in params.items()])
    assert g.spin_until(lambda: topic in dict(node.get_topic_names_and_types()), 30)
    return node


def test_stop_capture_writes_what_was_received_before_it(ros_env, tmp_path):
    """Messages in the subscription's queue whose callbacks have not run yet are written."""
    from std_msgs.msg import Float64

    g = Graph(ros_env, tmp_path)
    node = None
    try:
        pub = g.node.create_publisher(Float64, '/bench/burst', CAPTURE_QOS)
        # #13 item 8: a relative bag_path is taken from data_directory (made if missing)
        data = tmp_path / 'data'
        node = unspun_identifier(g, '/bench/burst', data_directory=str(data))
        reply = node._on_start_capture(StartCapture.Request(
            bag_path='runs/burst', topics=['/bench/burst']),
            StartCapture.Response())
        assert reply.success, reply.message
        assert reply.bag_path == str(data / 'runs' / 'burst')
        assert g.spin_until(lambda: pub.get_subscription_count() > 0, 30)
        for k in range(BURST):
            pub.publish(Float64(data=float(k)))
        time.sleep(3.0)  # DDS fills the capture's queue; no callback runs meanwhile
        stop = node._on_stop_capture(StopCapture.Request(), StopCapture.Response())
        assert stop.success and stop.messages_written == BURST, stop.message
        series = read_series(stop.bag_path, {'x': '/bench/burst:data'}, 'log')
        np.testing.assert_array_equal(series['x'][1], np.arange(BURST))
    finally:
        if node is not None:
            node.destroy_node()
        g.close()


def test_a_capture_records_from_its_reply_on_in_its_sample_window(ros_env, tmp_path):
    """start_capture replies once every publisher has matched it; the window holds once."""
    g = Graph(ros_env, tmp_path)
    node = None
    try:
        pub = g.node.create_publisher(BenchMeasurement, '/bench/indexed', CAPTURE_QOS)
        node = unspun_identifier(g, '/bench/indexed')
        reply = node._on_start_capture(StartCapture.Request(
            bag_path=str(tmp_path / 'indexed'), topics=['/bench/indexed'],
            first_sample_index=100, last_sample_index=2000), StartCapture.Response())
        assert reply.success and 'samples 100..2000' in reply.message, reply.message
        # no wait for the match here: the reply came after it
        for k in range(3000):
            # every 7th step offered again with the one before it, as a waiting lockstep
            # bench and the scheduler do
            for index in ([k, k - 1, k] if k % 7 == 0 and k else [k]):
                pub.publish(BenchMeasurement(sample_index=index, output_torque_nm=float(k)))
        time.sleep(2.0)  # DDS fills the capture's queue; no callback runs meanwhile
        stop = node._on_stop_capture(StopCapture.Request(), StopCapture.Response())
        assert stop.success and 'missing' not in stop.message, stop.message
        series = read_series(stop.bag_path, {'k': '/bench/indexed:sample_index'}, 'log')
        np.testing.assert_array_equal(series['k'][1], np.arange(100, 2001))
        refused = node._on_start_capture(StartCapture.Request(
            bag_path=str(tmp_path / 'backwards'), topics=['/bench/indexed'],
            first_sample_index=50, last_sample_index=10), StartCapture.Response())
        assert not refused.success and 'last_sample_index 10 is before first_sample_index' \
            ' 50' in refused.message
        assert not (tmp_path / 'backwards').exists()
    finally:
        if node is not None:
            node.destroy_node()
        g.close()


def test_stop_capture_names_the_samples_a_capture_lost(ros_env, tmp_path):
    """A recorder that fell more than the publishers' history behind has a hole: said.

    The hole is made here by not sending samples 1000..1249 of a measurement stream; a
    controller state every 50 samples beside it is no hole.
    """
    from mrfdct_interfaces.msg import ControllerState

    g = Graph(ros_env, tmp_path)
    node = None
    try:
        measurement = g.node.create_publisher(BenchMeasurement, '/bench/holed', CAPTURE_QOS)
        state = g.node.create_publisher(ControllerState, '/bench/sparse', CAPTURE_QOS)
        node = unspun_identifier(g, '/bench/sparse')
        assert g.spin_until(lambda: '/bench/holed' in dict(node.get_topic_names_and_types()),
                            30)
        reply = node._on_start_capture(StartCapture.Request(
            bag_path=str(tmp_path / 'holed'), topics=['/bench/holed', '/bench/sparse']),
            StartCapture.Response())
        assert reply.success, reply.message
        sent = [k for k in range(3000) if not 1000 <= k < 1250]
        for k in sent:
            measurement.publish(BenchMeasurement(sample_index=k))
            if k % 50 == 0:
                state.publish(ControllerState(sample_index=k))
        time.sleep(2.0)  # DDS fills the capture's queues; no callback runs meanwhile
        stop = node._on_stop_capture(StopCapture.Request(), StopCapture.Response())
        assert stop.success, stop.message
        assert stop.message.endswith('; /bench/holed: 250 samples missing in 1 hole, the first '
                                     'after sample 999'), stop.message
        assert '/bench/sparse:' not in stop.message
        series = read_series(stop.bag_path, {'k': '/bench/holed:sample_index'}, 'log')
        np.testing.assert_array_equal(series['k'][1], sent)
    finally:
        if node is not None:
            node.destroy_node()
        g.close()


def test_a_capture_waits_for_a_publisher_the_new_node_has_not_seen_yet(ros_env, tmp_path,
                                                                       monkeypatch):
    """A just-started identifier may know a topic from its subscribers only (#16).

    It then used to record with a volatile subscription and wait for nobody: the driver's
    samples sent before it matched were lost (169 in a demo run). It now waits for the
    publisher, takes its history, and says when none came.
    """
    import threading

    from mrfdct_ros.nodes import dmdc_identifier
    from mrfdct_ros.nodes.common import RECORDED_STREAM_QOS

    g = Graph(ros_env, tmp_path)
    node = None
    # a participant of its own, as in its own process: discovery between participants takes
    # its time (within one it is immediate, and the race cannot happen)
    own, late = rclpy.Context(), rclpy.Context()
    rclpy.init(context=own, domain_id=g.domain_id)
    try:
        g.node.create_subscription(BenchMeasurement, '/bench/late', lambda m: None, STREAM_QOS)
        node = unspun_identifier(g, '/bench/late', context=own)
        replies = []
        starter = threading.Thread(target=lambda: replies.append(node._on_start_capture(
            StartCapture.Request(bag_path=str(tmp_path / 'late'), topics=['/bench/late'],
                                 first_sample_index=1), StartCapture.Response())))
        starter.start()
        time.sleep(0.5)
        # the driver: a participant that starts now, so it has not discovered the capture
        rclpy.init(context=late, domain_id=g.domain_id)
        driver = rclpy.create_node('late_driver', context=late)
        pub = driver.create_publisher(BenchMeasurement, '/bench/late', RECORDED_STREAM_QOS)
        for k in range(1, 101):  # at once: before the capture has matched
            pub.publish(BenchMeasurement(sample_index=k))
        starter.join()
        assert replies[0].success and 'no publisher' not in replies[0].message, \
            replies[0].message
        stop = node._on_stop_capture(StopCapture.Request(until_sample_index=100),
                                     StopCapture.Response())
        series = read_series(stop.bag_path, {'k': '/bench/late:sample_index'}, 'log')
        np.testing.assert_array_equal(series['k'][1], np.arange(1, 101))
        # nobody publishes: the reply says so once the wait is over
        monkeypatch.setattr(dmdc_identifier, '_CAPTURE_MATCH_WAIT_S', 1.0)
        g.node.create_subscription(BenchMeasurement, '/bench/nobody', lambda m: None,
                                   STREAM_QOS)
        assert g.spin_until(lambda: '/bench/nobody' in dict(node.get_topic_names_and_types()),
                            30)
        reply = node._on_start_capture(StartCapture.Request(
            bag_path=str(tmp_path / 'nobody'), topics=['/bench/nobody']),
            StartCapture.Response())
        assert reply.success and "no publisher yet of ['/bench/nobody']" in reply.message, \
            reply.message
        node._on_stop_capture(StopCapture.Request(), StopCapture.Response())
    finally:
        if node is not None:
            node.destroy_node()
        own.try_shutdown()
        late.try_shutdown()
        g.close()


def test_stop_capture_waits_for_a_held_sample_still_on_its_way(ros_env, tmp_path,
                                                              monkeypatch):
    """until_sample_index: the last samples of a held bench, sent after the stop, are in.

    Without it the bag ends where the queue did (the demo waited a fixed 0.5 s instead); a
    sample that never comes holds the stop for the wait at most (8 s; 2 s here), and the
    reply names its topic.
    """
    import threading

    from mrfdct_ros.nodes import dmdc_identifier

    monkeypatch.setattr(dmdc_identifier, '_CAPTURE_STOP_WAIT_S', 2.0)

    g = Graph(ros_env, tmp_path)
    node = None
    try:
        pub = g.node.create_publisher(BenchMeasurement, '/bench/indexed', CAPTURE_QOS)
        node = unspun_identifier(g, '/bench/indexed')

        def capture(name, sent, late, until):
            reply = node._on_start_capture(StartCapture.Request(
                bag_path=str(tmp_path / name), topics=['/bench/indexed'],
                first_sample_index=1), StartCapture.Response())
            assert reply.success, reply.message
            for k in sent:
                pub.publish(BenchMeasurement(sample_index=k))

            def send_late():
                time.sleep(0.5)
                for k in late:
                    pub.publish(BenchMeasurement(sample_index=k))
            sender = threading.Thread(target=send_late)
            sender.start()
            started = time.monotonic()
            stop = node._on_stop_capture(StopCapture.Request(until_sample_index=until),
                                         StopCapture.Response())
            sender.join()
            assert stop.success, stop.message
            series = read_series(stop.bag_path, {'k': '/bench/indexed:sample_index'}, 'log')
            return stop, series['k'][1], time.monotonic() - started

        stop, written, waited = capture('held', range(1, 201), range(201, 301), 300)
        np.testing.assert_array_equal(written, np.arange(1, 301))
        assert 'had not reached' not in stop.message and 0.4 < waited < 2.0, (stop.message,
                                                                           waited)
        stop, written, waited = capture('short', range(1, 51), (), 100)
        np.testing.assert_array_equal(written, np.arange(1, 51))
        assert "['/bench/indexed'] had not reached sample 100 after 2.0 s" in stop.message
        assert 2.0 <= waited < 4.0, waited
    finally:
        if node is not None:
            node.destroy_node()
        g.close()


def _start_a_recording_capture(g, n, tmp_path, attempts=3):
    """An identifier of its own and a capture of /bench/measurement that has recorded.

    The set-up of the killed-capture test, not what it checks. Fast DDS 2.14's shared-memory
    transport (forced by rmw_fastrtps for ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) can leave
    a process started after a SIGKILL unreachable: its port is the killed one's, which the
    processes that were up keep writing to (eProsima/Fast-DDS#5053, fix proposed in #4737).
    Two fresh-clone runs saw the third identifier ready but its service unanswered for 30 s.
    Then another one is started (the unreachable one stays up, so that the new one gets a port
    of its own) and the figure is measured on it; each retry is printed.
    """
    for attempt in range(attempts):
        suffix = f'r{attempt}' if attempt else ''
        namespace = f'/run{n}{suffix}'
        identifier = g.start(f'identifier_{namespace[1:]}', 'dmdc_identifier', namespace=namespace,
                             params={'model_directory': tmp_path / 'm',
                                     'diagnostics_period_s': 0.1})
        counts = {}  # this identifier's capture counts, from its diagnostics
        diagnostics = g.node.create_subscription(
            DiagnosticArray, '/diagnostics', lambda a, ns=f'{namespace}/', c=counts: c.update(
                {v.key: int(v.value) for s in a.status
                 if s.hardware_id.startswith(ns) for v in s.values
                 if v.key.startswith('messages ')}), 10)
        bag = tmp_path / f'capture{n}{suffix}'
        try:
            reply = g.call(g.node.create_client(StartCapture, f'{namespace}/start_capture'),
                           StartCapture.Request(bag_path=str(bag),
                                                topics=['/bench/measurement']), timeout=20.0)
            assert reply.success, reply.message
            # The capture records from when the driver has matched its reader (discovery
            # takes a moment). Its own counts, not a count of readers: the killed run's
            # reader lingers in discovery until its lease ends (30 s once, a loaded
            # fresh-clone run). The kill timer starts at its first message: counted from this
            # process's view of that reader instead, a capture beside the other test sessions
            # had received nothing when it was killed 3 s later (the bag: its header only).
            recording = g.spin_until(
                lambda c=counts: c.get('messages /bench/measurement', 0) > 0, 20)
        except AssertionError as exc:  # g.call's: unreachable
            recording, reason = False, str(exc).splitlines()[0]
        else:
            reason = 'its capture recorded nothing in 20 s'
        g.node.destroy_subscription(diagnostics)
        if recording:
            return identifier, bag
        print(f'[set-up] identifier {namespace}: {reason}; starting another')
    raise AssertionError(f'no identifier of run {n} recorded in {attempts} attempts\n'
                         f'{g.logs()}')


def test_a_killed_capture_loses_at_most_the_last_second(ros_env, tmp_path):
    """SIGKILL of the identifier at random moments of a live capture, then the repair."""
    import subprocess
    import sys
    import warnings
    from pathlib import Path

    from mrfdct_ros.bags.reader import BagSalvageWarning

    repair = Path(sys.prefix) / 'bin' / 'mrfdct-bag-repair'
    g = Graph(ros_env, tmp_path)
    try:
        seen = []  # (wall time, sample index) of every measurement this process receives
        g.node.create_subscription(
            BenchMeasurement, '/bench/measurement',
            lambda m: seen.append((time.monotonic(), m.sample_index)), RECORD_QOS)
        g.start('plant', 'plant', params_files=['plant.yaml'],
                params={'clock_mode': 'realtime', 'publish_truth': False})
        g.start('driver', 'driver', params_files=['driver.yaml'])
        assert g.spin_until(lambda: len(seen) > 100, 30), g.logs()
        rng = np.random.default_rng(7)
        for n, run_s in enumerate(rng.uniform(1.0, 4.0, size=3)):
            identifier, bag = _start_a_recording_capture(g, n, tmp_path)
            g.spin_until(lambda: False, run_s)
            identifier.kill()  # SIGKILL: nothing is closed
            killed_at = time.monotonic()
            identifier.wait(10)
            g.procs.remove(identifier)
            assert not (bag / 'metadata.yaml').exists()
            # the reader salvages the intact chunks by itself, with a warning
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter('always')
                salvaged = read_series(bag, {'k': '/bench/measurement:sample_index'})
            assert any(issubclass(w.category, BagSalvageWarning) for w in caught)
            result = subprocess.run([str(repair), str(bag)], capture_output=True, text=True,
                                    timeout=60)
            assert result.returncode == 0, result.stdout + result.stderr
            assert 'kept' in result.stdout and (bag / 'metadata.yaml').exists()
            indices = read_series(bag, {'k': '/bench/measurement:sample_index'})['k'][1]
            np.testing.assert_array_equal(indices, salvaged['k'][1])
            # Lost: the messages this process received before the kill that the bag's tail
            # lacks, and how long before the kill the first of them came. Counted in messages
            # and wall time, not sample indices: a realtime plant that stalls (2.3 s once, on a
            # fresh-clone run) skips the indices it could not publish in time.
            tail = [t for t, k in seen if k > indices[-1] and t <= killed_at]
            lost, lost_s = len(tail), killed_at - tail[0] if tail else 0.0
            print(f'[figure] capture SIGKILLed after {run_s:.2f} s: {len(indices)} messages '
                  f'kept, {lost} messages (from {lost_s:.3f} s before the kill) lost')
            # every sample from the first one the capture got (its reader matches the
            # driver's writer a moment after start_capture) up to the last flushed one: all
            # that this process received in that range is in the bag (a realtime plant that
            # falls behind skips samples, so the range itself may have holes)
            assert np.all(np.diff(indices) > 0)
            received = {k for _, k in seen if indices[0] <= k <= indices[-1]}
            missing = sorted(received - set(indices.astype(int).tolist()))
            assert not missing, missing[:20]
            assert lost_s <= 1.0, (lost, lost_s)       # at most the last second
    finally:
        g.close()
