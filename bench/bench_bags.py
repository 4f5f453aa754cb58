"""Bag decoding and identification from bags: speed and peak memory.

Messages per second decoded by the vectorised path and by rosbags (one object per message),
side by side, and end-to-end seconds and peak memory for identifying a model from bags of
1e5, 1e6 and 1e7 BenchMeasurement messages (one bag read resampled into a SegmentStore on
disk, then features, DMDc Gram accumulation and free-run metrics a block at a time). Each
read and each identification is its own process; peak memory is sampled above the resident
size at its start, for the read alone (values kept in memory) and for the whole
identification (flat).

    .venv/bin/python bench/bench_bags.py [--sizes 1e5,1e6,1e7] [--out out/bench/bags.json]
"""

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
MSGTYPE = 'mrfdct_interfaces/msg/BenchMeasurement'
FIELDS = {'output_torque_nm': '/bench/measurement:output_torque_nm',
          'clutch1_current_a': '/bench/measurement:clutch1_current_a'}


def current_rss_mb() -> float:
    """Resident memory now, MB (the peak may have been higher, e.g. while importing)."""
    pages = int(Path('/proc/self/statm').read_text().split()[1])
    return pages * resource.getpagesize() / 2**20


class PeakRss:
    """Samples the resident memory every 2 ms from a thread: the peak of what runs inside."""

    def __enter__(self):
        self.base = self.peak = current_rss_mb()
        self.running = True
        self.thread = threading.Thread(target=self._sample, daemon=True)
        self.thread.start()
        return self

    def _sample(self):
        while self.running:
            self.peak = max(self.peak, current_rss_mb())
            time.sleep(0.002)

    def __exit__(self, *exc):
        self.running = False
        self.thread.join()
        self.peak = max(self.peak, current_rss_mb())


def encoded_measurements(n: int, seed: int = 0) -> list[bytes]:
    """N distinct CDR BenchMeasurements of a plant excitation run, encoded with numpy."""
    from mrfdct_ros.bags import make_typestore
    from mrfdct_ros.bags.cdr_layout import field_layout
    from mrfdct_ros.ident.excitation import excitation_current
    from mrfdct_ros.plant import BenchPlant

    typestore = make_typestore()
    template = typestore.types[MSGTYPE](
        header=typestore.types['std_msgs/msg/Header'](
            stamp=typestore.types['builtin_interfaces/msg/Time'](sec=0, nanosec=0),
            frame_id='bench'),
        sample_index=0, clutch1_current_a=0.0, clutch2_current_a=0.0, output_torque_nm=0.0,
        input_speed_rad_s=150.0, output_speed_rad_s=0.0, status=0)
    raw = bytes(typestore.serialize_cdr(template, MSGTYPE))
    layout = field_layout(raw, MSGTYPE, typestore)
    block = np.tile(np.frombuffer(raw, np.uint8), (n, 1))
    period = 200_000  # simulate a period and repeat it: the plant is not what is measured
    current = excitation_current(period * 1e-3, seed=seed)
    trace = BenchPlant(seed=seed).simulate(np.c_[current, np.zeros(period)])
    k = np.arange(n)
    ns = 10**9 + k * 1_000_000
    values = {'header.stamp.sec': (ns // 10**9).astype('<i4'),
              'header.stamp.nanosec': (ns % 10**9).astype('<u4'),
              'sample_index': k.astype('<u8'),
              'clutch1_current_a': trace.measured_current_a[k % period, 0].astype('<f8'),
              'output_torque_nm': trace.measured_torque_nm[k % period].astype('<f8')}
    for path, column in values.items():
        offset = layout.fields[path][0]
        block[:, offset:offset + column.itemsize] = column.view(np.uint8).reshape(n, -1)
    return [row.tobytes() for row in block]


def write_bag(path: Path, n: int) -> float:
    from mrfdct_ros.bags.writer import BagWriter

    started = time.perf_counter()
    raws = encoded_measurements(n)
    with BagWriter(path) as bag:
        for k, raw in enumerate(raws):
            bag.write('/bench/measurement', MSGTYPE, 10**9 + k * 1_000_000, raw)
    return time.perf_counter() - started


def decode_rates(n: int) -> dict:
    from mrfdct_ros.bags import make_typestore
    from mrfdct_ros.bags.fast import decode_fields

    typestore = make_typestore()
    raws = encoded_measurements(n)
    paths = {'t': 'output_torque_nm', 'i': 'clutch1_current_a', 'sec': 'header.stamp.sec',
             'nsec': 'header.stamp.nanosec'}
    started = time.perf_counter()
    fast = decode_fields(raws, MSGTYPE, typestore, paths)
    fast_s = time.perf_counter() - started
    sample = raws[:100_000]
    started = time.perf_counter()
    objects = [typestore.deserialize_cdr(raw, MSGTYPE) for raw in sample]
    slow_s = time.perf_counter() - started
    assert np.array_equal(fast['t'][:len(sample)], [m.output_torque_nm for m in objects])
    return {'messages': n, 'fast_msgs_per_s': n / fast_s,
            'rosbags_msgs_per_s': len(sample) / slow_s}


def read_one(bag: Path, fast: bool) -> dict:
    """In this (fresh) process: read the bag's two channels into memory, nothing else."""
    from mrfdct_ros.bags.reader import read_series

    started = time.perf_counter()
    with PeakRss() as memory:
        read_series(bag, FIELDS, fast=fast)
    return {'read_s': time.perf_counter() - started,
            'read_peak_rss_above_start_mb': memory.peak - memory.base}


def identify_one(bag: Path, fast: bool) -> dict:
    """In this (fresh) process: identify from the bag end to end, as mrfdct-identify does.

    The bag is read once, resampled into a SegmentStore on disk, and fitted and evaluated
    from there a block at a time.
    """
    from mrfdct_ros.bags.reader import segments_from_bags
    from mrfdct_ros.ident import fit_model
    from mrfdct_ros.ident.spec import load_specs
    from mrfdct_ros.ident.store import SegmentStore

    spec = load_specs(REPO / 'config' / 'data' / 'model_specs.yaml')['gear1_forward_paper']
    started = time.perf_counter()
    with PeakRss() as memory, SegmentStore(bag.parent) as store:
        segments = segments_from_bags([bag], FIELDS, spec.dt_s, fast=fast, store=store)
        resampled_s = time.perf_counter() - started
        store_mb = store.size_bytes / 1e6
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            model = fit_model(spec, segments)
    total_s = time.perf_counter() - started
    return {'identify_s': total_s, 'read_and_resample_s': resampled_s,
            'fit_and_metrics_s': total_s - resampled_s, 'store_mb': store_mb,
            'peak_rss_above_start_mb': memory.peak - memory.base,
            'fit_percent': model.fits[0]['fit_percent']}


def _print(row: dict) -> None:
    print(f"{row['messages']:>9} msgs {row['path']:<8} bag {row['bag_mb']:7.1f} MB  read "
          f"{row['read_s']:6.2f} s ({row['read_msgs_per_s'] / 1e3:4.0f} k msg/s, peak "
          f"+{row['read_peak_rss_above_start_mb']:4.0f} MB)  identify {row['identify_s']:6.2f} s"
          f" (read+resample {row['read_and_resample_s']:6.2f} s, fit+metrics "
          f"{row['fit_and_metrics_s']:5.2f} s, peak +{row['peak_rss_above_start_mb']:4.0f} MB,"
          f" store {row['store_mb']:5.0f} MB)  fit {row['fit_percent']:.1f} %", flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--sizes', default='1e5,1e6,1e7')
    parser.add_argument('--rosbags-up-to', type=float, default=1e6,
                        help='largest size also identified through rosbags objects')
    parser.add_argument('--out', default=str(REPO / 'out' / 'bench' / 'bags.json'))
    parser.add_argument('--one', nargs=3, help=argparse.SUPPRESS)  # mode bag fast|rosbags
    parser.add_argument('--write', nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.write:
        print(write_bag(Path(args.write[0]), int(float(args.write[1]))))
        return
    if args.one:
        mode, bag, fast = args.one[0], Path(args.one[1]), args.one[2] == 'fast'
        print(json.dumps(read_one(bag, fast) if mode == 'read' else identify_one(bag, fast)))
        return
    (REPO / 'out').mkdir(exist_ok=True)
    rates = decode_rates(1_000_000)
    print(f"decode 1e6 BenchMeasurements: vectorised {rates['fast_msgs_per_s'] / 1e6:.1f} M "
          f"msg/s, rosbags objects {rates['rosbags_msgs_per_s'] / 1e3:.0f} k msg/s")
    rows = []
    for n in (int(float(s)) for s in args.sizes.split(',')):
        with tempfile.TemporaryDirectory(dir=REPO / 'out') as folder:
            bag = Path(folder) / 'bag'
            subprocess.run([sys.executable, __file__, '--write', str(bag), str(n)], check=True,
                           capture_output=True)
            for fast in (True, False):
                if not fast and n > args.rosbags_up_to:
                    continue
                row = {'messages': n, 'path': 'fast' if fast else 'rosbags',
                       'bag_mb': sum(f.stat().st_size for f in bag.iterdir()) / 1e6}
                for mode in ('read', 'identify'):  # each in a fresh process
                    out = subprocess.run([sys.executable, __file__, '--one', mode, str(bag),
                                          row['path']], capture_output=True, text=True,
                                         check=True)
                    row.update(json.loads(out.stdout.strip().splitlines()[-1]))
                row['read_msgs_per_s'] = n / row['read_s']
                rows.append(row)
                _print(row)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({'decode': rates, 'identify': rows}, indent=2))


if __name__ == '__main__':
    main()
