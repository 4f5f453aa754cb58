"""What one Publisher.publish of a BenchMeasurement costs, by readers in other processes.

The 1 kHz path publishes each sample to readers in other processes through Fast DDS's
shared-memory transport, synchronously: the writer's thread pays for the write and for waking
each reader. Measured back to back (the caches and both CPUs busy) and paced at 1 kHz by
sleeping (as a node does between samples: the reader's CPU has gone idle).

.venv/bin/python bench/bench_publish.py [--readers 0 1 3] [--samples 5000]
    [--out out/bench/publish.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
TOPIC = '/bench/measurement'  # in a domain of its own; bench_lockstep's idle readers take it


def publish_costs(node, readers: int, samples: int, paced: bool) -> np.ndarray:
    """Wall time of each publish() in us, with `readers` reader processes matched."""
    from mrfdct_interfaces.msg import BenchMeasurement

    from mrfdct_ros.nodes.common import RECORDED_STREAM_QOS

    procs = [subprocess.Popen([sys.executable, REPO / 'bench' / 'bench_lockstep.py',
                               '--as-idle-reader']) for _ in range(readers)]
    publisher = node.create_publisher(BenchMeasurement, TOPIC, RECORDED_STREAM_QOS)
    try:
        deadline = time.monotonic() + 30.0
        while publisher.get_subscription_count() < readers:
            if time.monotonic() > deadline:
                raise RuntimeError(f'only {publisher.get_subscription_count()} of {readers} '
                                   'readers matched in 30 s')
            time.sleep(0.05)
        time.sleep(1.0)  # the readers' own discovery of this writer
        msg = BenchMeasurement()
        costs = np.empty(samples)
        for k in range(samples):
            msg.sample_index = k
            start = time.perf_counter_ns()
            publisher.publish(msg)
            costs[k] = time.perf_counter_ns() - start
            if paced:
                time.sleep(0.001)
        return costs[samples // 10:] / 1e3  # after a warm-up
    finally:
        node.destroy_publisher(publisher)
        for proc in procs:
            proc.kill()
            proc.wait()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--readers', type=int, nargs='+', default=[0, 1, 3])
    parser.add_argument('--samples', type=int, default=5000)
    parser.add_argument('--out', default=str(REPO / 'out' / 'bench' / 'publish.json'))
    args = parser.parse_args(argv)
    import rclpy

    from mrfdct_ros.nodes.common import use_fastdds_profiles

    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('ROS_DOMAIN_ID', '48')
    use_fastdds_profiles()
    rclpy.init()
    node = rclpy.create_node('bench_publish')
    rows = []
    try:
        for readers in args.readers:
            for paced in (False, True):
                costs = publish_costs(node, readers, args.samples, paced)
                rows.append({'readers': readers, 'paced_1khz': paced,
                             'median_us': float(np.median(costs)),
                             'p90_us': float(np.percentile(costs, 90)),
                             'mean_us': float(costs.mean())})
                print(f"{readers} readers in other processes, "
                      f"{'paced at 1 kHz (sleeping)' if paced else 'back to back':26s}: "
                      f"publish median {rows[-1]['median_us']:6.1f} us, "
                      f"p90 {rows[-1]['p90_us']:6.1f} us, mean {rows[-1]['mean_us']:6.1f} us")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(rows, indent=1))
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
