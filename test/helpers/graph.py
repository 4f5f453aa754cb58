"""Run mrfdct_ros nodes as separate processes (as `ros2 run` would) and talk to them."""

import contextlib
import gc
import os
import time
from pathlib import Path

import rclpy
from rclpy.experimental import EventsExecutor

from helpers import processes
from helpers.ros2_cli import stop_daemon
from mrfdct_ros.demo.client import wait_until_server_matched

REPO = Path(__file__).resolve().parents[2]

# A test process that answers lockstep steps itself can stall (garbage collection, a loaded CI
# machine) for longer than the wall-clock takeover times. The driver then answers the waiting
# steps, the plant runs ahead faster than the test's subscriptions take the samples, and the
# test loses some. Tests in which the test process is the controller, and the takeover is not
# what they test, start the nodes with these: a stall of the test only pauses the plant.
PATIENT_PLANT = {'lockstep_timeout_s': 60.0}
PATIENT_DRIVER = {'lockstep_command_timeout_s': 30.0}
# The README's real-time set-up for a node on the wall clock: SCHED_FIFO where permitted (the
# node warns and runs on the normal scheduler where not). Beside the other test sessions, a
# realtime plant or driver on the normal scheduler got too little CPU to keep to its clock.
REALTIME_SETUP = {'realtime_priority': 10}
# For a lockstep loop that only has to keep running while a test waits on something of the
# wall clock (another process starting, a flood): free running it takes all the CPU it gets,
# which the other test sessions wait for. The samples are the same, at a fixed pace.
WAITING_PACE = {'lockstep_max_steps_per_s': 250.0}


@contextlib.contextmanager
def realtime_test_thread(priority=REALTIME_SETUP['realtime_priority']):
    """This thread on SCHED_FIFO meanwhile, as REALTIME_SETUP puts a node's executor thread.

    For a test whose own thread answers a realtime plant's samples. Where not permitted it
    runs on the normal scheduler. Back on it before the graph closes: a FIFO thread that
    deletes a DDS participant can spin forever (mrfdct_ros.nodes.common, the teardown).
    """
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        print(f'[set-up] SCHED_FIFO for the test thread: not permitted ({exc.strerror})')
    try:
        yield
    finally:
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def node_command(executable, namespace='/bench', params_files=(), params=None):
    """Command line of lib/mrfdct_ros/<executable>, with config files from the source tree."""
    return processes.node_command(executable, namespace,
                                  [REPO / 'config' / p for p in params_files], params)


class Graph:
    """Started node processes plus an in-test rclpy node, all in a domain of their own.

    Each graph reserves a fresh ROS domain: a new participant in a domain that earlier
    (stopped) peers used was seen not to discover every new peer.
    """

    count = 0
    open_graphs = 0

    def __init__(self, env, log_dir):
        from domain_coordinator import domain_id

        # No automatic garbage collection in this process while a graph runs: a full one
        # paused it up to 224 ms in a run of the graph tests (a gc.callbacks probe), near the
        # udp tests' 0.3 s watchdog, and one such stall ended a test's commanding with the
        # driver ramping the coil down. Here this process only records and sends samples;
        # what it leaves is collected once the last graph closes.
        gc.disable()
        Graph.open_graphs += 1
        self.log_dir, self.procs = Path(log_dir), []
        start = int(env.get('ROS_DOMAIN_ID', '1'))
        self._domain = domain_id(_Counter(start + 1 + Graph.count))
        self.domain_id = self._domain.__enter__()
        self.env = dict(env, ROS_DOMAIN_ID=str(self.domain_id))
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        Graph.count += 1
        self.node = rclpy.create_node('test_client', context=self.context)
        self.executor = EventsExecutor(context=self.context)  # as the nodes: keeps up with them
        self.executor.add_node(self.node)
        # Service calls go through a node and executor of their own: this process's 1 kHz
        # subscriptions can fall behind on a loaded machine, and a response queued behind
        # their backlog went unanswered for 30 s (two burners).
        self.call_node = rclpy.create_node('test_caller', context=self.context)
        self.call_executor = EventsExecutor(context=self.context)
        self.call_executor.add_node(self.call_node)
        self._callers = {}

    def start(self, name, executable, **kwargs):
        proc = processes.start(node_command(executable, **kwargs), self.env,
                               self.log_dir / f'{name}.log')
        self.procs.append(proc)
        return proc

    def start_composed(self, name, nodes, namespace='/bench'):
        """One `composed` process hosting {node: (config params files, params)}."""
        command = processes.composed_command(
            {node: ([REPO / 'config' / f for f in files], params)
             for node, (files, params) in nodes.items()}, self.log_dir, namespace)
        proc = processes.start(command, self.env, self.log_dir / f'{name}.log')
        self.procs.append(proc)
        return proc

    def start_nodes(self, nodes, composed=False):
        """{node: (config params files, params)}, each its own process or all in one.

        composed: True puts every node in one `composed` process; a collection of node names
        puts those in it and starts the others as processes of their own.
        """
        together = set(nodes) if composed is True else set(composed or ())
        if together - set(nodes):
            raise ValueError(f'composed: {sorted(together - set(nodes))} not among {list(nodes)}')
        if together:
            self.start_composed('composed', {n: spec for n, spec in nodes.items()
                                             if n in together})
        for name, (files, params) in nodes.items():
            if name not in together:
                self.start(name, name, params_files=files, params=params)

    def spin_until(self, predicate, timeout, step=0.01, spin_once=None):
        """Spin (this process's executor, or `spin_once`) until predicate() or the timeout."""
        spin_once = spin_once or (lambda: self.executor.spin_once(timeout_sec=step))
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                return False
            spin_once()
        return True

    def wait_until_matched_by(self, topic, msg_type, qos, accept=lambda msg: True,
                              timeout=30.0):
        """Wait until the process publishing `topic` has matched this process's earlier readers.

        An action client's wait_for_server says only that this side has matched the server.
        A goal sent then can lose its first feedback, which is volatile: the server's
        feedback writer may not have matched the client's reader yet (seen under load). This
        process announces its readers to the other one in one ordered discovery stream, so a
        new reader that receives a sample (`accept`ed) from that process proves the process
        has matched every reader created before it, the action client's among them.
        """
        got = []
        sub = self.node.create_subscription(
            msg_type, topic, lambda msg: accept(msg) and got.append(msg), qos)
        try:
            assert self.spin_until(lambda: got, timeout), \
                f'no sample on {topic} in {timeout} s\n{self.logs()}'
        finally:
            self.node.destroy_subscription(sub)

    def call(self, client, request, timeout=30.0):
        """Call the service that client names, through this graph's own calling node.

        Once the server has matched the caller (so that no response is lost), and without
        waiting behind the backlog of this process's subscriptions, which are still served.
        """
        name = client.srv_name
        caller = self._callers.get(name)
        if caller is None:
            caller = self._callers[name] = self.call_node.create_client(client.srv_type, name)
        assert self._spin_calls_until(caller.service_is_ready, timeout), \
            f'service {name} not available in {timeout} s\n{self.logs()}'
        assert wait_until_server_matched(self.call_node, name, self._spin_calls_until,
                                         timeout), \
            f'the server of {name} did not match the client in {timeout} s\n{self.logs()}'
        future = caller.call_async(request)
        assert self._spin_calls_until(future.done, timeout), \
            f'no response from {name} in {timeout} s\n{self.logs()}'
        return future.result()

    def _spin_calls_until(self, predicate, timeout):
        return self.spin_until(predicate, timeout, spin_once=self._spin_calls_once)

    def _spin_calls_once(self):
        # the calls first, then one callback of this process's own (as spin_until)
        self.call_executor.spin_once(timeout_sec=0.0)
        self.executor.spin_once(timeout_sec=0.001)

    def logs(self):
        return '\n'.join(f'--- {p.log_path.name}\n{processes.log_text(p)}' for p in self.procs)

    def wait_until_started(self, timeout=30.0):
        """Wait (bounded) until every node process has said it is ready, or has exited.

        A test may end before its nodes have finished starting; stopping a node in the middle
        of its start was seen, rarely, to leave it hanging, which is not what any test here
        is about. A node that never becomes ready shows as such in its exit code.
        """
        deadline = time.monotonic() + timeout
        for proc in self.procs:
            while proc.poll() is None and ' ready' not in processes.log_text(proc) and \
                    time.monotonic() < deadline:
                time.sleep(0.05)

    def close(self):
        self.wait_until_started()
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.executor.shutdown()
        self.call_executor.remove_node(self.call_node)
        self.call_node.destroy_node()
        self.call_executor.shutdown()
        rclpy.try_shutdown(context=self.context)
        codes = processes.stop_all(self.procs)
        # before the domain is released: a daemon left behind would answer the next graph
        # that takes this domain with the old graph's nodes, and it runs for two hours
        try:
            stop_daemon(self.domain_id)
        finally:
            self._domain.__exit__(None, None, None)
            Graph.open_graphs -= 1
            if not Graph.open_graphs:
                gc.enable()
        return codes


class _Counter:
    """Domain id candidates from a start value, within 1..100."""

    def __init__(self, start):
        self.value = start - 1

    def __call__(self):
        self.value += 1
        return (self.value - 1) % 100 + 1
