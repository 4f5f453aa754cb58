"""Controller benchmarks: compute time per step, end-to-end latency over DDS, tracking RMSE.

1. TorqueControlCore.step() compute time (median, p99) with the inverse-model feedforward.
2. Realtime graph (plant, driver, torque_controller, shift_scheduler as processes) at 500 Hz
   and 1 kHz: latency from a measurement's stamp (taken by the plant) to the command's
   receipt by a subscriber of current_command (a driver-like hop), missed deadlines (later
   than one sample) per thousand, beside the floor of a bare rclpy ping-pong in the same run.
3. The paper's ten tracking groups in three modes (feedforward + PID, PID, feedforward), with
   the same logic and physics in one process (bench/ sample clock, no DDS), beside the paper.

.venv/bin/python bench/bench_control.py [--skip-graph] [--out out/bench/control.json]
"""

import argparse
import json
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'test'))


def compute_time(models):
    from mrfdct_ros.control import ControllerConfig, Reference, TorqueControlCore

    core = TorqueControlCore(ControllerConfig(), models)
    times = []
    for k in range(20_000):
        t = k * 0.001
        reference = Reference(1, (40 + 20 * np.sin(6 * t), 120 * np.cos(6 * t), 0.0))
        start = time.perf_counter()
        core.step(t, reference, 40.0)
        times.append(time.perf_counter() - start)
    times = np.array(times[1000:]) * 1e6
    return {'median_us': float(np.median(times)), 'p99_us': float(np.percentile(times, 99))}


def paper_groups(models):
    from mrfdct_ros.control import ControllerConfig, TorqueControlCore
    from mrfdct_ros.control.closed_loop import run_closed_loop
    from mrfdct_ros.control.scheduler import load_scenarios
    from mrfdct_ros.plant import BenchPlant

    scenarios = load_scenarios(REPO / 'config' / 'data' / 'scenarios.yaml')
    rows = []
    for name, scenario in scenarios.items():
        if scenario.paper_rmse_nm is None:
            continue
        gear = scenario.segments[0].gear
        parts = scenario.sample(np.arange(int(round(scenario.duration_s / 0.001))) * 0.001)
        start = int(round(scenario.evaluate_from_s / 0.001))
        row = {'scenario': name, 'paper_rmse_nm': scenario.paper_rmse_nm}
        for mode in ('feedforward_pid', 'pid', 'feedforward'):
            core = TorqueControlCore(ControllerConfig(mode=mode), models)
            trace = run_closed_loop(BenchPlant(seed=3), core, gear, *parts)
            error = trace['reference_nm'][start:] - trace['measured_nm'][start:]
            row[mode] = float(np.sqrt(np.mean(error**2)))
        rows.append(row)
    return rows


def ping_pong_floor(env, log_dir, samples=2000):
    import rclpy
    from helpers import processes
    from helpers.interface_echo import QOS
    from mrfdct_interfaces.msg import ClutchCurrents

    echo = processes.start([sys.executable, REPO / 'test' / 'helpers' / 'interface_echo.py'],
                           env, Path(log_dir) / 'echo.log')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']))
    node = rclpy.create_node('ping', context=context)
    rtts, sent = [], {}
    pub = node.create_publisher(ClutchCurrents, '/mrfdct_test/in/ClutchCurrents', QOS)

    def on_back(msg):
        if msg.sample_index in sent:
            rtts.append(time.perf_counter() - sent.pop(msg.sample_index))
    node.create_subscription(ClutchCurrents, '/mrfdct_test/out/ClutchCurrents', on_back, QOS)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    time.sleep(1.0)
    for k in range(samples):
        sent[k] = time.perf_counter()
        pub.publish(ClutchCurrents(sample_index=k))
        until = time.perf_counter() + 0.01
        while k in sent and time.perf_counter() < until:
            executor.spin_once(timeout_sec=0.001)
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    processes.stop(echo)
    rtts = np.array(rtts) * 1e3
    return {'round_trip_median_ms': float(np.median(rtts)),
            'round_trip_p99_ms': float(np.percentile(rtts, 99)), 'samples': int(len(rtts))}


def graph_latency(env, log_dir, model_dir, sample_time_s, publish_all, seconds=8.0,
                  composed=False):
    """publish_all False: no truth topic, controller_state every 20th step.

    composed: plant, driver, controller and scheduler in one `composed` process (this
    process still takes the commands over DDS from it: one hop).
    """
    from helpers.graph import Graph
    from mrfdct_interfaces.msg import ClutchCurrents

    from mrfdct_ros.nodes.common import STREAM_QOS, seconds_from_stamp

    g = Graph(env, log_dir)
    latencies = []

    def on_command(msg):
        if msg.header.stamp.sec or msg.header.stamp.nanosec:
            now = g.node.get_clock().now().nanoseconds * 1e-9
            latencies.append(now - seconds_from_stamp(msg.header.stamp))
    g.node.create_subscription(ClutchCurrents, '/bench/current_command', on_command,
                               STREAM_QOS)
    nodes = {'plant': (['plant.yaml'], {'clock_mode': 'realtime',
                                        'physics.sample_time_s': sample_time_s,
                                        'publish_truth': publish_all}),
             'driver': (['driver.yaml'], {})}
    # The inverse models were identified at 1 ms, so at other rates the controller runs PID.
    with_models = abs(sample_time_s - 0.001) < 1e-12
    controller = {'dt_nominal_s': sample_time_s, 'wait_for_reference': False,
                  'mode': 'feedforward_pid' if with_models else 'pid',
                  'state_every_n': 1 if publish_all else 20}
    if with_models:
        controller.update(gear1_inverse_model=model_dir / 'gear1_inverse.yaml',
                          gear2_inverse_model=model_dir / 'gear2_inverse.yaml')
    nodes['torque_controller'] = (['controller.yaml'], controller)
    nodes['shift_scheduler'] = (['scheduler.yaml'], {'dt_s': sample_time_s})
    g.start_nodes(nodes, composed)
    try:
        g.spin_until(lambda: len(latencies) > 200, 60)
        latencies.clear()
        g.spin_until(lambda: False, seconds, step=0.001)
    finally:
        g.close()
    values = np.array(latencies) * 1e3
    if not len(values):
        raise RuntimeError(f'no commands at {sample_time_s} s sample time:\n{g.logs()}')
    return {'sample_time_s': sample_time_s, 'mode': controller['mode'],
            'publish_all': publish_all, 'composed': composed,
            'commands': int(len(values)),
            'commands_per_s': float(len(values) / seconds),
            'latency_median_ms': float(np.median(values)),
            'latency_p99_ms': float(np.percentile(values, 99)),
            'missed_deadlines_per_1000': float(1000 * np.mean(values > sample_time_s * 1e3))}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--skip-graph', action='store_true', help='no DDS latency runs')
    parser.add_argument('--out', default=str(REPO / 'out' / 'bench' / 'control.json'))
    args = parser.parse_args(argv)
    warnings.simplefilter('ignore')
    from helpers.models import inverse_models

    # removed at exit, also after an error (each run's logs and bags were left in /tmp)
    scratch = tempfile.TemporaryDirectory(prefix='bench_control_')
    work = Path(scratch.name)
    models = inverse_models(work)
    results = {'compute': compute_time(models)}
    print(f"controller step: median {results['compute']['median_us']:.1f} us, "
          f"p99 {results['compute']['p99_us']:.1f} us")
    if not args.skip_graph:
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                   ROS_DOMAIN_ID=os.environ.get('ROS_DOMAIN_ID', '42'))
        results['ping_pong'] = ping_pong_floor(env, work)
        floor = results['ping_pong']
        print(f"bare rclpy ping-pong (2 hops): median {floor['round_trip_median_ms']:.3f} ms, "
              f"p99 {floor['round_trip_p99_ms']:.3f} ms")
        results['graph'] = [graph_latency(env, work, work, dt, publish_all)
                            for publish_all in (True, False) for dt in (0.002, 0.001)]
        for row in results['graph']:
            print(f"realtime {1 / row['sample_time_s']:.0f} Hz ({row['mode']}, "
                  f"{'all topics' if row['publish_all'] else 'lean'}): stamp -> command "
                  f"receipt median {row['latency_median_ms']:.3f} ms, p99 "
                  f"{row['latency_p99_ms']:.3f} ms, {row['commands_per_s']:.0f} commands/s, "
                  f"missed deadlines {row['missed_deadlines_per_1000']:.1f} per 1000")
    results['paper_groups'] = paper_groups(models)
    # issue #11's goals: FF+PID <= 0.5 x paper and <= 0.7 x PID; FF alone <= paper
    print(f'\n{"group":>15} {"paper":>7} {"FF+PID":>7} {"PID":>7} {"FF":>7}  (RMSE, N*m)'
          '   FF+PID/paper (<= 0.5)  FF+PID/PID (<= 0.7)  FF/paper (<= 1)')
    for row in results['paper_groups']:
        ratios = (row['feedforward_pid'] / row['paper_rmse_nm'],
                  row['feedforward_pid'] / row['pid'], row['feedforward'] / row['paper_rmse_nm'])
        row['goals_met'] = bool(ratios[0] <= 0.5 and ratios[1] <= 0.7 and ratios[2] <= 1.0)
        print(f"{row['scenario']:>15} {row['paper_rmse_nm']:7.3f} {row['feedforward_pid']:7.3f} "
              f"{row['pid']:7.3f} {row['feedforward']:7.3f}   {ratios[0]:20.2f}  "
              f"{ratios[1]:19.2f}  {ratios[2]:15.2f}{'' if row['goals_met'] else '  MISSED'}")
    met = sum(row['goals_met'] for row in results['paper_groups'])
    print(f"feedforward goals met on {met} of {len(results['paper_groups'])} groups "
          '(plant profile paper_bench, batch closed loop)')
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(results, indent=1))
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
