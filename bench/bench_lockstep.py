"""Lockstep throughput of the sim graph over DDS: steps per second and CPU per node.

The closed loop of `make demo`: plant (lockstep) -> driver -> torque_controller (feedforward
+ PID with identified inverse models) -> driver -> plant, four process hops per step, with the
shift scheduler running a long sine scenario and an observer recording /bench/measurement.
Each step waits for the one before it, so the rate is set by the latency of the chain, and
the CPU of each node on it, not by the machine's total CPU.

.venv/bin/python bench/bench_lockstep.py [--seconds 10] [--composed | --compose NODES]
    [--idle-readers N] [--out out/bench/lockstep.json]

--compose plant,driver puts the named nodes in one process and the others in their own: the
simulated bench and its driver as one unit (on the bench the driver reaches the bench
controller over UDP, not DDS), the controller and scheduler as separate processes.

--idle-readers N adds N processes that only subscribe to /bench/measurement and drop what they
take, as the demo's disabled controller and idle excitation node do: what a reader off the
chain costs the chain.
"""

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'test'))

SCENARIOS = """
sine_reading: raised_cosine
settle_s: 0.5
scenarios:
  long_sine: {type: sine, gear: 1, frequency_hz: 1.5, amplitude_nm: 50, bias_nm: 10,
              duration_s: 600}
"""


def cpu_seconds(pid: int, thread: int | None = None) -> float:
    """User + system CPU time of a process (or of one of its threads), s."""
    path = f'/proc/{pid}/stat' if thread is None else f'/proc/{pid}/task/{thread}/stat'
    fields = Path(path).read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def cpu_split(pid: int) -> tuple[float, float]:
    """CPU seconds of (the whole process, its main thread).

    The main thread runs the executor and every callback; the others are Fast DDS's.
    """
    return cpu_seconds(pid), cpu_seconds(pid, pid)


def idle_reader() -> None:
    """A process that takes every /bench/measurement and does nothing with it."""
    import rclpy
    from mrfdct_interfaces.msg import BenchMeasurement
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor

    from mrfdct_ros.nodes.common import STREAM_QOS

    rclpy.init()
    node = rclpy.create_node('idle_reader')
    node.create_subscription(BenchMeasurement, '/bench/measurement', lambda msg: None,
                             STREAM_QOS)
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():  # its spin() busy-waits (mrfdct_ros.nodes.common.run_nodes)
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass


def lockstep_rate(env, work: Path, seconds: float, composed: bool | list[str] = False,
                  idle_readers: int = 0) -> dict:
    """Steps/s over `seconds` after a 2 s warm-up, and each node's share of one core.

    composed: the four nodes in one process and executor (`composed`), not four processes;
    or the names of the nodes to put in that process (the others run in their own).
    idle_readers: this many extra processes taking every measurement (idle_reader()).
    """
    from helpers import processes
    from helpers.graph import Graph
    from mrfdct_interfaces.msg import BenchMeasurement

    from mrfdct_ros.nodes.common import STREAM_QOS

    g = Graph(env, work)
    last = [-1]

    def on_measurement(msg):
        last[0] = max(last[0], msg.sample_index)
    g.node.create_subscription(BenchMeasurement, '/bench/measurement', on_measurement,
                               STREAM_QOS)
    nodes = {
        'plant': (['plant.yaml'], {}), 'driver': (['driver.yaml'], {}),
        'torque_controller': (['controller.yaml'], {
            'gear1_inverse_model': work / 'gear1_inverse.yaml',
            'gear2_inverse_model': work / 'gear2_inverse.yaml'}),
        'shift_scheduler': (['scheduler.yaml'], {'scenario_file': work / 'scenarios.yaml',
                                                 'autostart_scenario': 'long_sine'})}
    g.start_nodes(nodes, composed)
    for k in range(idle_readers):
        g.procs.append(processes.start([sys.executable, __file__, '--as-idle-reader'], g.env,
                                       work / f'idle_reader_{k}.log'))
    try:
        if not g.spin_until(lambda: last[0] > 500, 60):
            raise RuntimeError(f'the lockstep loop did not start:\n{g.logs()}')
        g.spin_until(lambda: False, 2.0)
        names = [p.log_path.stem for p in g.procs]
        cpu0 = [cpu_split(p.pid) for p in g.procs]
        step0, t0 = last[0], time.monotonic()
        g.spin_until(lambda: False, seconds)
        step1, t1 = last[0], time.monotonic()
        cpu1 = [cpu_split(p.pid) for p in g.procs]
    finally:
        g.close()
    steps, wall = step1 - step0, t1 - t0
    used = {n: (b[0] - a[0], b[1] - a[1]) for n, a, b in zip(names, cpu0, cpu1, strict=True)}
    return {'steps_per_s': steps / wall, 'realtime_factor': steps / wall * 0.001,
            'cpu_percent': {n: 100 * total / wall for n, (total, _) in used.items()},
            'cpu_us_per_step': {n: 1e6 * total / steps for n, (total, _) in used.items()},
            'main_thread_us_per_step': {n: 1e6 * main / steps
                                        for n, (_, main) in used.items()}}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=10.0, help='measured wall time, s')
    parser.add_argument('--composed', action='store_true',
                        help='the four nodes in one process (ros2 run mrfdct_ros composed)')
    parser.add_argument('--compose', metavar='NODES', default='',
                        help='these nodes (comma-separated, of plant, driver, '
                        'torque_controller, shift_scheduler) in one process, the others not')
    parser.add_argument('--idle-readers', type=int, default=0, metavar='N',
                        help='add N processes that only take /bench/measurement')
    parser.add_argument('--as-idle-reader', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--out', default=str(REPO / 'out' / 'bench' / 'lockstep.json'))
    args = parser.parse_args(argv)
    if args.as_idle_reader:
        idle_reader()
        return
    from helpers.models import inverse_models

    # removed at exit, also after an error (each run's logs and bags were left in /tmp)
    scratch = tempfile.TemporaryDirectory(prefix='bench_lockstep_')
    work = Path(scratch.name)
    inverse_models(work)
    (work / 'scenarios.yaml').write_text(SCENARIOS)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=os.environ.get('ROS_DOMAIN_ID', '42'))
    composed = True if args.composed else [n for n in args.compose.split(',') if n]
    result = lockstep_rate(env, work, args.seconds, composed, args.idle_readers)
    result['composed'] = composed
    readers = f', {args.idle_readers} idle readers' if args.idle_readers else ''
    how = (' (composed, one process)' if composed is True else
           f" ({' + '.join(composed)} in one process)" if composed else '')
    print(f"lockstep closed loop over DDS{how}{readers}: "
          f"{result['steps_per_s']:.0f} steps/s "
          f"({result['realtime_factor']:.2f}x real time at 1 kHz)")
    for name, percent in result['cpu_percent'].items():
        total, main = result['cpu_us_per_step'][name], result['main_thread_us_per_step'][name]
        print(f'  {name:18s} {percent:5.1f} % of a core, {total:6.0f} us CPU per step: '
              f'{main:4.0f} us executor and callbacks, {total - main:4.0f} us DDS threads')
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=1))
    print(f'wrote {args.out}')


if __name__ == '__main__':
    main()
