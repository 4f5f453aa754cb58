"""`mrfdct-demo`: the paper's study on the simulated bench, every node its own process.

Starts plant, driver, shift scheduler, torque controller, excitation and identifier as
`ros2 run` would, in a ROS domain of their own on localhost, runs the study
(mrfdct_ros.demo.study) and writes the report (out/demo/report.md).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path

from mrfdct_ros.plant.profiles import DEFAULT_PROFILE, PROFILES

__all__ = ['main']


# the nodes of the 1 kHz loop, which --composed runs in one process. Not the excitation node
# (`composed` can host it): with it the experiments' loop ran so fast that, under two CPU
# burners, the recorder in its own process fell over a second behind and its capture lost
# 2701 of 12042 messages.
_LOOP_NODES = ('plant', 'driver', 'shift_scheduler', 'torque_controller')


def _loop_nodes(text: str) -> tuple[str, ...]:
    names = tuple(n for n in text.split(',') if n)
    if not names or len(set(names)) < len(names) or not set(names) <= set(_LOOP_NODES):
        raise argparse.ArgumentTypeError(
            f"{text!r}: each of {', '.join(_LOOP_NODES)} at most once, comma-separated")
    return names


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage block
        self.exit(2, f'error: mrfdct-demo: {message} (see --help)\n')


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog='mrfdct-demo', description=__doc__.split('\n\n')[0],
        epilog='The report lands in OUT/report.md with results.json, PNG plots and the MCAP '
               'bags; node logs in OUT/logs.')
    parser.add_argument('--quick', action='store_true',
                        help='shortened experiments (about a minute of bench time; for tests)')
    parser.add_argument('--realtime', action='store_true',
                        help='plant on the wall clock instead of lockstep (figures then vary '
                             'with the machine load)')
    together = parser.add_mutually_exclusive_group()
    together.add_argument('--composed', action='store_const', const=_LOOP_NODES,
                          dest='compose', default=(),
                          help='plant, driver, shift scheduler and torque controller in one '
                               'process and executor (`composed`) instead of four: the same '
                               'figures, a faster loop')
    together.add_argument('--compose', type=_loop_nodes, metavar='NODES',
                          help='only these of them in one process, comma-separated (e.g. '
                               'plant,driver: the simulated bench and its driver as one unit, '
                               'the controller and scheduler in processes of their own)')
    parser.add_argument('--plant', choices=sorted(PROFILES), default=DEFAULT_PROFILE,
                        help='plant profile (default: %(default)s, calibrated against the '
                             'paper; hysteretic: the stress case), docs/plant_calibration.md')
    parser.add_argument('--out', type=Path, default=Path('out/demo'),
                        help='output folder (default: out/demo)')
    parser.add_argument('--sample-bags', type=Path, metavar='DIR',
                        help='only record the sample bags (experiments and the upshift '
                             'series, no tracking, no report) and copy them into DIR')
    return parser


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _reserve_domain(env: dict):
    """(context manager holding it, domain id): a ROS domain no other run here holds."""
    start = int(env.get('ROS_DOMAIN_ID') or os.getpid() % 100 + 1)
    try:
        from domain_coordinator import domain_id
    except ImportError:
        return None, start
    candidates = iter([(start + k - 1) % 100 + 1 for k in range(100)])
    holder = domain_id(lambda: next(candidates))
    return holder, holder.__enter__()


def node_commands(study, compose=()) -> dict[str, list[str]]:
    """{process name: command line} of the study's nodes; those in compose share one process."""
    from mrfdct_ros.demo import processes
    from mrfdct_ros.demo.setups import NAMESPACE
    from mrfdct_ros.paths import find_data

    commands, together = {}, {}
    for entry in study.node_setup():
        files = [find_data(f'config/{name}') for name in entry.config_files]
        if entry.executable in compose:
            together[entry.executable] = (files, entry.params)
            continue
        commands[entry.executable] = processes.node_command(
            entry.executable, f'/{NAMESPACE}', files, entry.params)
    if together:
        commands['composed'] = processes.composed_command(together, study.out / 'logs',
                                                          f'/{NAMESPACE}')
    return commands


def main(argv=None) -> int:
    """Run the demo; exit 0 with the report written, 1 with a one-line reason."""
    args = _parser().parse_args(argv)
    # SIGTERM (timeout, a CI runner, systemd) stops the nodes as Ctrl-C does: none outlive it
    signal.signal(signal.SIGTERM, _interrupt)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    env.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE',
                                           'RMW_IMPLEMENTATION', 'AMENT_PREFIX_PATH')})
    holder, domain = _reserve_domain(env)
    env['ROS_DOMAIN_ID'] = str(domain)
    try:
        return _run(args, env, domain)
    finally:
        if holder is not None:
            holder.__exit__(None, None, None)


def _run(args, env: dict, domain: int) -> int:
    import rclpy

    from mrfdct_ros.demo import processes
    from mrfdct_ros.demo.client import BenchClient, DemoError
    from mrfdct_ros.demo.report import rmse_table, write_report
    from mrfdct_ros.demo.setups import NAMESPACE
    from mrfdct_ros.demo.study import Plan, Study

    clock = 'realtime' if args.realtime else 'lockstep'
    plan = (Plan.quick_plan(clock, args.plant) if args.quick
            else Plan(clock_mode=clock, plant_profile=args.plant))
    study = Study(args.out, plan)
    try:
        study.prepare()
    except OSError as exc:
        print(f'demo failed: cannot prepare the output folder {args.out}: {exc}',
              file=sys.stderr)
        return 1
    study.say(f"mrfdct_ros demo: {'quick' if plan.quick else 'full'} plan, {clock} clock, "
              f'plant profile {plan.plant_profile}, '
              f'ROS domain {domain} (localhost only), output {study.out}')
    procs = []
    context = rclpy.Context()
    bench = None
    code = 1
    try:
        for name, command in node_commands(study, args.compose).items():
            proc = processes.start(command, env, study.out / 'logs' / f'{name}.log')
            proc.name = name
            procs.append(proc)
        hosted = f"; composed hosts {', '.join(args.compose)}" if args.compose else ''
        study.say('started ' + ', '.join(p.name for p in procs) + ' (logs in '
                  f"{study.out / 'logs'}){hosted}")
        rclpy.init(context=context, domain_id=domain)
        bench = BenchClient(context, f'/{NAMESPACE}')

        def healthy():
            for proc in procs:
                if proc.poll() is not None:
                    tail = processes.log_text(proc).strip().splitlines()[-3:]
                    raise DemoError(f'node {proc.name} exited with code {proc.returncode}: '
                                    + ' | '.join(tail))
        bench.health = healthy
        hold = study.start_hold_index
        bench.wait_for_graph(held_at=hold if hold >= 0 else None)
        started = time.monotonic()
        study.experiments(bench)
        if args.sample_bags:
            study.upshifts(bench)
            study.copy_bags(args.sample_bags)
        else:
            study.identification(bench)
            study.tracking(bench)
            study.upshifts(bench)
            study.results['run'] = {'quick': plan.quick, 'clock_mode': clock,
                                    'plant_profile': plan.plant_profile,
                                    'seconds': time.monotonic() - started,
                                    'plan': vars(plan)}
            study.say('5/5 report')
            report = write_report(study)
            print("\nTracking RMSE (N*m), beside the paper's:\n" +
                  rmse_table(study.results['tracking']), flush=True)
            study.say(f'report: {report}')
        code = 0
    except (DemoError, OSError) as exc:
        print(f'demo failed: {exc} (node logs in {study.out / "logs"})', file=sys.stderr)
    except KeyboardInterrupt:
        print('demo interrupted', file=sys.stderr)
    finally:
        # a second Ctrl-C or SIGTERM during the clean-up must not orphan the nodes
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if bench is not None:
            bench.health = None
            bench.close()
        rclpy.try_shutdown(context=context)
        codes = dict(zip((p.name for p in procs), processes.stop_all(procs), strict=True))
        bad = {name: c for name, c in codes.items() if c not in (0, -2)}
        if bad and code == 0:
            print(f'demo failed: nodes did not shut down cleanly: {bad}', file=sys.stderr)
            code = 1
    return code


if __name__ == '__main__':
    sys.exit(main())
