"""Every custom message and action travels between two processes over Fast DDS intact."""

import sys
import time
from pathlib import Path

import pytest
from helpers import processes
from helpers.interface_echo import FEEDBACK_SEED, QOS, RESULT_SEED
from helpers.interface_values import ACTION_NAMES, MESSAGE_NAMES, fill, to_plain

rclpy = pytest.importorskip('rclpy')
from rclpy.action import ActionClient  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

ECHO = Path(__file__).parent / 'helpers' / 'interface_echo.py'


@pytest.fixture(scope='module')
def graph(ros_env, tmp_path_factory):
    proc = processes.start([sys.executable, ECHO], ros_env,
                           tmp_path_factory.mktemp('echo') / 'echo.log')
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('interface_test', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    yield node, executor, proc
    node.destroy_node()
    executor.shutdown()
    rclpy.try_shutdown(context=context)
    assert processes.stop(proc) in (0, -2, 130), processes.log_text(proc)


def spin_until(executor, predicate, timeout):
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.05)
    return True


@pytest.mark.parametrize('name', MESSAGE_NAMES)
def test_message_crosses_processes(graph, name):
    import mrfdct_interfaces.msg as msg

    node, executor, proc = graph
    cls = getattr(msg, name)
    received = []
    sub = node.create_subscription(cls, f'/mrfdct_test/out/{name}', received.append, QOS)
    pub = node.create_publisher(cls, f'/mrfdct_test/in/{name}', QOS)
    sent = fill(cls(), seed=5)
    # Publish until the echo's subscription has matched and the copy came back.
    ok = spin_until(executor, lambda: received or (pub.publish(sent) and False), 30.0)
    assert ok, f'no {name} came back; echo log:\n{processes.log_text(proc)}'
    assert to_plain(received[0]) == to_plain(sent)
    node.destroy_subscription(sub)
    node.destroy_publisher(pub)


@pytest.mark.parametrize('name', ACTION_NAMES)
def test_action_crosses_processes(graph, name):
    import mrfdct_interfaces.action as action

    node, executor, proc = graph
    cls = getattr(action, name)
    goals = []
    sub = node.create_subscription(cls.Goal, f'/mrfdct_test/out/{name}_Goal', goals.append, QOS)
    client = ActionClient(node, cls, f'/mrfdct_test/{name.lower()}')
    assert spin_until(executor, client.server_is_ready, 30.0), processes.log_text(proc)
    # The goal echo subscription must match before the goal is sent.
    assert spin_until(executor, lambda: sub.get_publisher_count() > 0, 30.0)
    feedback = []
    goal = fill(cls.Goal(), seed=6)
    # Feedback and the goal echo are volatile topics, and server_is_ready() and our side's
    # publisher count do not say that the server's writers have matched our readers yet:
    # a loaded run lost the first goal's feedback. So goals go out until one of each came
    # back, as the messages above are published until their copy comes back.
    for _ in range(5):
        future = client.send_goal_async(goal, feedback_callback=feedback.append)
        assert spin_until(executor, future.done, 30.0)
        handle = future.result()
        assert handle.accepted
        result_future = handle.get_result_async()
        assert spin_until(executor, result_future.done, 30.0)
        if spin_until(executor, lambda: goals and feedback, 2.0):
            break
    assert goals and feedback, (len(goals), len(feedback))
    assert to_plain(goals[0]) == to_plain(goal)
    assert to_plain(feedback[0].feedback) == to_plain(fill(cls.Feedback(), FEEDBACK_SEED))
    assert to_plain(result_future.result().result) == to_plain(fill(cls.Result(), RESULT_SEED))
    client.destroy()
    node.destroy_subscription(sub)
