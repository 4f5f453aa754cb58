"""The bench path in real time: bench controller -> driver (udp) -> controller -> driver -> bench.

As on the bench, every part is a process of its own on 127.0.0.1:
* bench/standin.py, a stand-in for the bench controller (the paper's myRIO): it sends
  a feedback datagram per period on its own clock (the simulated bench, BenchPlant, driven by
  the commanded currents) and times each sample from its feedback to the first command that
  answers it (the command's `answers` field, docs/udp_protocol.md);
* driver (udp backend), torque_controller (feedforward + PID with identified inverse models
  at 1 kHz, PID at 500 Hz), shift_scheduler running the paper's 3 Hz sine (gear 1, group f),
  and dmdc_identifier capturing /bench/measurement.
Beside it, in the same run: a bare UDP echo between two processes and a bare rclpy ping-pong
(back to back), before each rate's rows the floors of the bench path paced and timed by the
same stand-in (bench/floor_relay.py: a bare UDP answer, and two DDS hops with nothing else),
and optionally the sim graph (plant node in realtime, see bench_control.py). A command later
than one period, or none, is a missed deadline. Each row ends with issue #14's goals for it.

.venv/bin/python bench/bench_realtime.py [--rates 1000 500] [--seconds 60] [--burners 2]
    [--sim-graph] [--out out/bench/realtime.json]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'test'))
sys.path.insert(0, str(REPO / 'bench'))

WARM_UP_S = 3.0
SCENARIOS = """
sine_reading: raised_cosine
settle_s: 0.5
scenarios:
  long_sine: {type: sine, gear: 1, frequency_hz: 3.0, amplitude_nm: 50, bias_nm: 20,
              duration_s: 3600}
"""
UDP_ECHO = """
import socket, sys
sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
sock.bind(('127.0.0.1', 0))
print(sock.getsockname()[1], flush=True)
while True:
    data, peer = sock.recvfrom(256)
    sock.sendto(data[:32], peer)
"""


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def latency_figures(latency_ms: np.ndarray, answered: np.ndarray, period_ms: float) -> dict:
    """Median, p99, p99.9 of the answered samples; missed (late or none) per 1000."""
    values = latency_ms[answered]
    missed = (~answered) | (latency_ms > period_ms)
    return {'samples': int(len(answered)), 'answered': int(answered.sum()),
            'lost_commands': int((~answered).sum()),
            'median_ms': float(np.median(values)) if len(values) else None,
            'p99_ms': float(np.percentile(values, 99)) if len(values) else None,
            'p999_ms': float(np.percentile(values, 99.9)) if len(values) else None,
            'max_ms': float(values.max()) if len(values) else None,
            'missed_deadlines_per_1000': float(1000 * missed.mean())}


def udp_echo(samples: int = 2000) -> dict:
    """Round trip of a 48-byte datagram answered with 32 bytes by another process."""
    echo = subprocess.Popen([sys.executable, '-c', UDP_ECHO], stdout=subprocess.PIPE, text=True)
    try:
        target = ('127.0.0.1', int(echo.stdout.readline()))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.settimeout(1.0)
            rtts = []
            for _ in range(samples):
                start = time.perf_counter()
                sock.sendto(bytes(48), target)
                sock.recv(256)
                rtts.append(time.perf_counter() - start)
                time.sleep(0.0005)
    finally:
        echo.kill()
        echo.wait()
        echo.stdout.close()
    rtts = np.array(rtts) * 1e3
    return {'round_trip_median_ms': float(np.median(rtts)),
            'round_trip_p99_ms': float(np.percentile(rtts, 99))}


def renice(pid: int, niceness: int) -> None:
    """Every thread of process pid at niceness (Linux sets it per thread; new ones inherit)."""
    for tid in os.listdir(f'/proc/{pid}/task'):
        try:
            os.setpriority(os.PRIO_PROCESS, int(tid), niceness)
        except ProcessLookupError:  # a thread that has just ended
            pass


def cpu_percent_during(pids: dict[str, int], wait) -> dict[str, float]:
    """Percent of a core each process used while wait() ran."""
    from bench_lockstep import cpu_seconds

    before = {name: cpu_seconds(pid) for name, pid in pids.items()}
    start = time.monotonic()
    wait()
    wall = time.monotonic() - start
    return {name: 100 * (cpu_seconds(pid) - before[name]) / wall for name, pid in pids.items()}


def start_standin(env, driver_port: int, rate_hz: float, seconds: float,
                  record: Path) -> subprocess.Popen:
    """The stand-in, its port on its first stdout line; its clock starts at a stdin line."""
    return subprocess.Popen(
        [sys.executable, REPO / 'bench' / 'standin.py', '--driver-port', str(driver_port),
         '--rate-hz', str(rate_hz), '--seconds', str(WARM_UP_S + seconds + 1.0),
         '--out', str(record)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        env=env)


def standin_figures(record: Path, rate_hz: float, seconds: float) -> dict:
    """The stand-in's record of the measured window (after the warm-up) as figures."""
    data = np.load(record)
    period_s = 1.0 / rate_hz
    first = int(WARM_UP_S * rate_hz)
    last = first + int(seconds * rate_hz)
    answered = data['answered_ns'][first:last] >= 0
    latency_ms = (data['answered_ns'][first:last] - data['sent_ns'][first:last]) / 1e6
    return {**latency_figures(latency_ms, answered, period_s * 1e3),
            'command_datagrams_per_s': float(data['datagrams']) /
            (len(data['sent_ns']) * period_s),
            'keepalive_datagrams': int(data['keepalives']),
            'standin_late_p99_ms': float(np.percentile(data['late_ns'][first:last], 99) / 1e6)}


def floor_path(env, work: Path, rate_hz: float, seconds: float, kind: str) -> dict:
    """The bench path's floors, paced and timed as the bench path is.

    The stand-in against bench/floor_relay.py: kind 'udp' (one process answers at once) or
    'rclpy' (two processes, two DDS hops, nothing else).
    """
    run = work / f'{rate_hz:.0f}hz_floor_{kind}'
    run.mkdir()
    relay = [sys.executable, REPO / 'bench' / 'floor_relay.py']
    port = free_udp_port()
    record = run / 'standin.npz'
    procs, logs = {}, []
    standin = None
    try:
        if kind == 'rclpy':
            logs.append((run / 'echo.log').open('w'))
            procs['floor_echo'] = subprocess.Popen(relay + ['echo'], env=env, stdout=logs[-1],
                                                   stderr=subprocess.STDOUT)
        edge = subprocess.Popen(relay + ['udp' if kind == 'udp' else 'edge', '--port',
                                         str(port)], env=env, stdout=subprocess.PIPE, text=True)
        procs['floor_udp' if kind == 'udp' else 'floor_edge'] = edge
        if edge.stdout.readline().strip() != 'ready':
            raise RuntimeError(f'floor_relay {kind} did not start (exit code {edge.wait()})')
        standin = start_standin(env, port, rate_hz, seconds, record)
        standin.stdout.readline()  # its port: the relay answers the datagrams' sender
        standin.stdin.write('go\n')
        standin.stdin.close()
        time.sleep(WARM_UP_S)
        cpu = cpu_percent_during({name: proc.pid for name, proc in procs.items()} |
                                 {'standin': standin.pid}, lambda: time.sleep(seconds))
        standin.wait(timeout=WARM_UP_S + seconds + 30)
    finally:
        for proc in [*procs.values(), standin]:
            if proc is not None:
                if proc.poll() is None:
                    proc.kill()
                proc.wait()
                if proc.stdout:
                    proc.stdout.close()
        for log in logs:
            log.close()
    return {'kind': kind, 'rate_hz': rate_hz, 'seconds': seconds,
            **standin_figures(record, rate_hz, seconds), 'cpu_percent': cpu}


def bench_path(env, work: Path, rate_hz: float, seconds: float, composed: bool = False,
               capture: bool = True, priority: int = 0, off_path_nice: int = 0) -> dict:
    """The bench path at rate_hz for `seconds` after a warm-up; figures and CPU per process.

    composed: driver, torque_controller and shift_scheduler in one process (`composed`).
    """
    from helpers.graph import Graph
    from helpers.processes import log_text
    from mrfdct_interfaces.srv import StartCapture, StopCapture

    period_s = 1.0 / rate_hz
    run = work / f"{rate_hz:.0f}hz{'_composed' if composed else ''}"
    run.mkdir()
    g = Graph(env, run)
    driver_port = free_udp_port()
    record = run / 'standin.npz'
    standin = start_standin(env, driver_port, rate_hz, seconds, record)
    try:
        bench_port = int(standin.stdout.readline())
        driver = {'backend': 'udp', 'bench_port': bench_port, 'local_port': driver_port,
                  'command_rate_hz': rate_hz, 'realtime_priority': priority}
        with_models = abs(period_s - 0.001) < 1e-12  # the inverse models are at 1 ms
        controller = {'dt_nominal_s': period_s, 'state_every_n': 20,
                      'realtime_priority': priority,
                      'mode': 'feedforward_pid' if with_models else 'pid'}
        if with_models:
            controller.update(gear1_inverse_model=work / 'gear1_inverse.yaml',
                              gear2_inverse_model=work / 'gear2_inverse.yaml')
        nodes = {'driver': (['driver.yaml'], driver),
                 'torque_controller': (['controller.yaml'], controller),
                 'shift_scheduler': (['scheduler.yaml'], {
                     'dt_s': period_s, 'scenario_file': work / 'scenarios.yaml',
                     'autostart_scenario': 'long_sine', 'realtime_priority': priority})}
        g.start_nodes(nodes, composed)
        if capture:
            g.start('dmdc_identifier', 'dmdc_identifier', params={'model_directory': run / 'm'})
        if not g.spin_until(lambda: g.node.count_publishers('/bench/measurement') > 0 and
                            g.node.count_subscribers('/bench/measurement') >= 2, 30):
            raise RuntimeError(f'the graph did not come up:\n{g.logs()}')
        if off_path_nice:
            for proc in g.procs:
                if proc.log_path.stem in ('shift_scheduler', 'dmdc_identifier'):
                    renice(proc.pid, off_path_nice)
        if capture:
            client = g.node.create_client(StartCapture, '/bench/start_capture')
            deadline = time.monotonic() + 30.0
            while True:
                # the identifier's own discovery of the driver can trail this process's
                # (a 60 s run refused its second row so: topics not on the graph yet)
                started = g.call(client, StartCapture.Request(bag_path=str(run / 'capture'),
                                                              topics=['/bench/measurement']))
                if started.success or 'not on the graph yet' not in started.message or \
                        time.monotonic() > deadline:
                    break
                g.spin_until(lambda: False, 0.5)
            if not started.success:
                raise RuntimeError(f'the capture did not start: {started.message}')
        standin.stdin.write('go\n')
        standin.stdin.close()
        g.spin_until(lambda: False, WARM_UP_S)  # measured from WARM_UP_S on its clock
        procs = {p.log_path.stem: p.pid for p in g.procs} | {'standin': standin.pid}
        logged = [len(log_text(p)) for p in g.procs]
        cpu = cpu_percent_during(procs, lambda: g.spin_until(lambda: False, seconds))
        # what the nodes logged in the measured window (the stand-in's end is a fault too)
        logs = '\n'.join(log_text(p)[start:] for p, start in zip(g.procs, logged, strict=True))
        stop = g.call(g.node.create_client(StopCapture, '/bench/stop_capture'),
                      StopCapture.Request()) if capture else None
        standin.wait(timeout=WARM_UP_S + seconds + 30)
    finally:
        if standin.poll() is None:
            standin.kill()
        standin.wait()
        standin.stdout.close()
        codes = g.close()
    dropped = re.findall(r'acting on the newest measurement: (\d+) older', logs)
    watchdog = logs.count('watchdog: no current command')
    faults = re.findall(r'fault latched: (.*)', logs)
    result = {'rate_hz': rate_hz, 'seconds': seconds, 'mode': controller['mode'],
              'composed': composed, 'realtime_priority': priority, 'off_path_nice': off_path_nice,
              **standin_figures(record, rate_hz, seconds),
              'controller_dropped_measurements': int(dropped[-1]) if dropped else 0,
              'watchdog_trips': watchdog, 'faults': faults,
              'captured_messages': int(stop.messages_written) if stop and stop.success
              else None,
              'cpu_percent': cpu, 'exit_codes': codes}
    return result


def goals(row: dict, ping_pong: dict, paced: dict) -> dict[str, tuple[bool, str]]:
    """Issue #14's goals for one bench-path row, against the floors of the same run.

    ping_pong: the back-to-back rclpy ping-pong; paced: the paced rclpy floor at this rate
    (its missed deadlines are "the ping-pong's own rate").
    """
    rate = row['rate_hz']
    period_ms = 1000.0 / rate
    out = {}
    if rate >= 1000:
        out['median'] = (row['median_ms'] <= 1.5 * ping_pong['round_trip_median_ms'],
                         f"{row['median_ms']:.2f} ms, bound 1.5 x "
                         f"{ping_pong['round_trip_median_ms']:.2f}")
        out['p99'] = (row['p99_ms'] <= 1.5 * ping_pong['round_trip_p99_ms'],
                      f"{row['p99_ms']:.2f} ms, bound 1.5 x {ping_pong['round_trip_p99_ms']:.2f}")
        bound = paced['missed_deadlines_per_1000'] + 1.0
        out['deadlines'] = (row['missed_deadlines_per_1000'] <= bound,
                         f"{row['missed_deadlines_per_1000']:.1f} missed per 1000, bound "
                         f"{bound:.1f}: the paced rclpy floor's + 1")
        out['full rate'] = (row['lost_commands'] == 0,
                            f"{row['lost_commands']} commands lost")
        out['watchdog'] = (row['watchdog_trips'] == 0, f"{row['watchdog_trips']} trips")
    else:
        out['deadlines'] = (row['missed_deadlines_per_1000'] <= 1.0,
                         f"{row['missed_deadlines_per_1000']:.1f} missed per 1000, bound 1; the "
                         f"paced rclpy floor missed {paced['missed_deadlines_per_1000']:.1f}")
        out['median'] = (row['median_ms'] <= period_ms,
                         f"{row['median_ms']:.2f} ms, bound {period_ms:.1f}")
    return out


def burners(count: int) -> list[subprocess.Popen]:
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(count)]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rates', type=float, nargs='+', default=[1000.0, 500.0])
    parser.add_argument('--seconds', type=float, default=60.0, help='measured time per rate')
    parser.add_argument('--burners', type=int, default=0, help='CPU burners for the run')
    parser.add_argument('--composed', action='store_true', help='also each rate with driver, '
                        'torque_controller and shift_scheduler in one process')
    parser.add_argument('--realtime-priority', type=int, default=0,
                        help='SCHED_FIFO priority of the loop nodes (their realtime_priority)')
    parser.add_argument('--off-path-nice', type=int, default=0,
                        help='niceness of the nodes off the latency path (shift_scheduler, '
                        'dmdc_identifier), as `ros2 run --prefix "nice -n N"` gives them')
    parser.add_argument('--no-capture', action='store_true',
                        help='without the identifier capturing (what the capture costs)')
    parser.add_argument('--sim-graph', action='store_true',
                        help='also the sim graph (plant node in realtime), 500 Hz and 1 kHz; '
                        'with --composed also its four nodes in one process')
    parser.add_argument('--out', default=str(REPO / 'out' / 'bench' / 'realtime.json'))
    args = parser.parse_args(argv)
    from bench_control import graph_latency, ping_pong_floor
    from helpers.models import inverse_models

    # removed at exit, also after an error (each run's logs and bags were left in /tmp)
    scratch = tempfile.TemporaryDirectory(prefix='bench_realtime_')
    work = Path(scratch.name)
    inverse_models(work)
    (work / 'scenarios.yaml').write_text(SCENARIOS)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=os.environ.get('ROS_DOMAIN_ID', '43'))
    load = burners(args.burners)
    try:
        results = {'burners': args.burners, 'udp_echo': udp_echo(),
                   'ping_pong': ping_pong_floor(env, work)}
        echo, floor = results['udp_echo'], results['ping_pong']
        print(f'{args.burners} CPU burners')
        print(f"bare UDP echo (2 processes): median {echo['round_trip_median_ms']:.3f} ms, "
              f"p99 {echo['round_trip_p99_ms']:.3f} ms")
        print(f"bare rclpy ping-pong (2 hops): median {floor['round_trip_median_ms']:.3f} ms, "
              f"p99 {floor['round_trip_p99_ms']:.3f} ms")
        results['floors'], results['bench_path'] = [], []
        for rate in args.rates:  # each rate's floors right before its rows: the same hour
            floors = {}
            for kind in ('udp', 'rclpy'):
                row = floor_path(env, work, rate, args.seconds, kind)
                results['floors'].append(row)
                floors[rate, kind] = row
                what = ('bare UDP answer (1 process)' if kind == 'udp' else
                        'bare rclpy edge + echo (2 hops, 2 processes)')
                print(f"floor {rate:.0f} Hz, {what}, paced by the stand-in: median "
                      f"{row['median_ms']:.3f} ms, p99 {row['p99_ms']:.3f} ms, p99.9 "
                      f"{row['p999_ms']:.3f} ms; missed deadlines "
                      f"{row['missed_deadlines_per_1000']:.1f} per 1000, lost "
                      f"{row['lost_commands']} of {row['samples']}; stand-in late p99 "
                      f"{row['standin_late_p99_ms']:.3f} ms")
            for composed in (False, True)[:1 + args.composed]:
                row = bench_path(env, work, rate, args.seconds, composed, not args.no_capture,
                                 args.realtime_priority, args.off_path_nice)
                results['bench_path'].append(row)
                row['goals'] = goals(row, floor, floors[rate, 'rclpy'])
                fifo = f', SCHED_FIFO {args.realtime_priority}' if args.realtime_priority \
                    else ''
                print(f"bench path {rate:.0f} Hz ({row['mode']}, {args.seconds:.0f} s"
                      f"{', composed' if composed else ''}{fifo}"
                      "): feedback -> "
                      f"command median {row['median_ms']:.3f} ms "
                      f"({row['median_ms'] / floor['round_trip_median_ms']:.1f}x ping-pong), "
                      f"p99 {row['p99_ms']:.3f} ms "
                      f"({row['p99_ms'] / floor['round_trip_p99_ms']:.1f}x), p99.9 "
                      f"{row['p999_ms']:.3f} ms, max {row['max_ms']:.1f} ms; missed deadlines "
                      f"{row['missed_deadlines_per_1000']:.1f} per 1000, lost commands "
                      f"{row['lost_commands']} of {row['samples']}, command datagrams "
                      f"{row['command_datagrams_per_s']:.0f}/s ({row['keepalive_datagrams']} "
                      f"keep-alives); watchdog trips {row['watchdog_trips']}, faults "
                      f"{row['faults'] or 'none'}; controller skipped "
                      f"{row['controller_dropped_measurements']} stale measurements; captured "
                      f"{row['captured_messages']} messages; stand-in late p99 "
                      f"{row['standin_late_p99_ms']:.3f} ms")
                print('  CPU, % of a core: ' + ', '.join(
                    f'{name} {percent:.0f}' for name, percent in row['cpu_percent'].items()))
                print('  goals: ' + '; '.join(
                    f"{name} {'met' if ok else 'NOT met'} ({text})"
                    for name, (ok, text) in row['goals'].items()))
        if args.sim_graph:
            results['sim_graph'] = [
                graph_latency(env, work, work, dt, False, seconds=10.0, composed=composed)
                for dt in (0.002, 0.001) for composed in (False, True)[:1 + args.composed]]
            for row in results['sim_graph']:
                how = 'composed' if row['composed'] else 'processes'
                print(f"sim graph {1 / row['sample_time_s']:.0f} Hz ({row['mode']}, lean, {how}): "
                      f"stamp -> command median {row['latency_median_ms']:.3f} ms, p99 "
                      f"{row['latency_p99_ms']:.3f} ms, {row['commands_per_s']:.0f} commands/s,"
                      f" missed deadlines {row['missed_deadlines_per_1000']:.1f} per 1000")
    finally:
        for proc in load:
            proc.kill()
            proc.wait()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(results, indent=1))
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
