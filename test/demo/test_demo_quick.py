"""`mrfdct-demo --quick` end to end: six node processes over DDS, bags, models, report."""

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip('rclpy')

from mrfdct_ros.bags.reader import segments_from_bags  # noqa: E402
from mrfdct_ros.demo.client import RUN_TAIL_SAMPLES  # noqa: E402
from mrfdct_ros.demo.processes import venv_executable  # noqa: E402
from mrfdct_ros.demo.report import repeatable_figures  # noqa: E402

PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'
# Floors of the held-out free-run fit for the quick plan's 6 s excitation runs on the
# paper_bench plant (the full plan fits better). A quick run measured: paper structures
# 87.0-89.9 %, best 94.4-97.1 %, local inverse banks 93.2-94.4 %.
FIT_FLOOR_PERCENT = {'paper': 80.0, 'best': 92.0, 'local': 90.0}
BEST_MARGIN_POINTS = 5.0   # docs/plant_calibration.md: the richer structure must show


@pytest.fixture(scope='module')
def demo_pair(ros_env, tmp_path_factory):
    """Two quick runs, one after the other: (out, stdout, results) of each.

    One after the other: run together under two CPU burners (14 busy processes on 2 cores)
    the recorders lost samples and the identification failed. The second runs the loop's
    four nodes in one process (--composed), which must not change a figure.
    """
    runs = []
    for k, extra in ((1, []), (2, ['--composed'])):
        out = tmp_path_factory.mktemp(f'demo{k}')
        run = subprocess.run([str(venv_executable('mrfdct_ros', 'mrfdct-demo')), '--quick',
                              '--out', str(out), *extra], env=ros_env, capture_output=True,
                             text=True, timeout=900)
        assert run.returncode == 0, f'{run.stdout[-3000:]}\n{run.stderr[-3000:]}'
        runs.append((out, run.stdout, json.loads((out / 'results.json').read_text())))
    return runs


def _warnings(demo_pair):
    """The nodes' warnings and errors of each run: what made a figure differ, if anything."""
    return [[f'{log.name}: {line}' for log in sorted((out / 'logs').glob('*.log'))
             for line in log.read_text(errors='replace').splitlines()
             if '[WARN]' in line or '[ERROR]' in line][:40] for out, _, _ in demo_pair]


@pytest.fixture(scope='module')
def demo(demo_pair):
    return demo_pair[0]


def test_two_quick_runs_repeat_every_figure_to_the_bit(demo_pair):
    """Issue #11 item 5: the bench is held between runs, so each starts on a sample index.

    The second run is composed (#14): one process for the loop (plant, driver, scheduler and
    controller) gives the same figures.
    """
    started = [re.search(r'started ([^(\n]*) \(logs', stdout).group(1).split(', ')
               for _, stdout, _ in demo_pair]
    assert sorted(started[0]) == ['dmdc_identifier', 'driver', 'excitation', 'plant',
                                  'shift_scheduler', 'torque_controller'], started[0]
    # the loop's four nodes in one process; the excitation node and the recorder on their own
    assert sorted(started[1]) == ['composed', 'dmdc_identifier', 'excitation'], started[1]
    first, second = (repeatable_figures(results) for _, _, results in demo_pair)
    assert len(first) > 250  # fits, model digests, every RMSE, every shift figure
    assert sum(k.endswith('coefficients_sha256') for k in first) == 10
    differing = {k: (first[k], second.get(k)) for k in first if first[k] != second.get(k)}
    assert not differing, (differing, _warnings(demo_pair))
    assert first.keys() == second.keys()


def test_progress_and_the_rmse_table_beside_the_paper(demo):
    _, stdout, results = demo
    for phase in ('1/5', '2/5', '3/5', '4/5', '5/5'):
        assert phase in stdout
    table = stdout[stdout.index("Tracking RMSE (N*m), beside the paper's"):]
    assert table.count('| gear') == 10 and '3.855' in table  # gear1_group_a's paper RMSE
    assert results['run']['quick'] and results['run']['clock_mode'] == 'lockstep'
    assert results['run']['plant_profile'] == 'paper_bench'
    assert 'plant profile paper_bench' in stdout


def test_experiments_were_recorded_to_readable_mcap_bags(demo):
    out, _, results = demo
    experiments = results['experiments']
    assert len(experiments) == 2 + 3 + 4  # an excitation per gear, the paper's sines
    for name, row in experiments.items():
        bag = Path(row['bag'])
        assert bag == out / 'bags' / name and (bag / 'metadata.yaml').is_file()
        # one measurement and one command per sample: the capture's sample window runs from
        # the sample after the hold to the next hold, RUN_TAIL_SAMPLES after the program
        assert row['messages'] == 2 * (round(row['duration_s'] * 1000) + RUN_TAIL_SAMPLES + 1)
    segment = segments_from_bags([out / 'bags' / 'gear2_excitation'],
                                 {'i': '/bench/measurement:clutch2_current_a'}, 0.001)[0]
    # the quick plan's 6 s excitation run and its ends
    assert len(segment) >= results['run']['plan']['excitation_s'] * 1000 \
        and np.ptp(segment.channels['i']) > 1.0


def test_identification_fits_every_model_above_its_floor(demo):
    _, _, results = demo
    table = results['identification']
    expected = {f'gear{g}_{v}' for g in (1, 2) for v in (
        'forward_paper', 'forward_best', 'inverse_paper', 'inverse_best', 'inverse_local')}
    assert set(table) == expected
    for spec, row in table.items():
        assert 'refused' not in row, (spec, row)
        held = [f for f in row['fits'].values() if f['held_out']]
        assert len(held) == (3 if row['gear'] == 1 else 4), spec
        floor = FIT_FLOOR_PERCENT[spec.rsplit('_', 1)[1]]
        assert min(f['fit_percent'] for f in held) > floor, (spec, held)
        assert row['spectral_radius'] < 1.0
        assert Path(row['model_path']).is_file()
    for gear in (1, 2):  # the richer structure beats the paper's on held-out data
        assert table[f'gear{gear}_forward_best']['mean_held_out_fit_percent'] >= \
            table[f'gear{gear}_forward_paper']['mean_held_out_fit_percent'] + BEST_MARGIN_POINTS


def test_feedforward_carries_the_load_on_every_group(demo):
    """Issue #11's goals, on all ten groups.

    FF + PID <= 0.5 x the paper's RMSE and <= 0.7 x PID alone; feedforward alone <= the
    paper's RMSE (the paper's whole controller).
    """
    _, _, results = demo
    tracking = results['tracking']
    assert len(tracking) == 10
    for name, row in tracking.items():
        rmse, paper = row['rmse_nm'], row['paper_rmse_nm']
        assert set(rmse) == {'feedforward_pid', 'pid', 'feedforward'}
        assert all(math.isfinite(v) and v > 0 for v in rmse.values())
        assert rmse['feedforward_pid'] <= 0.5 * paper, (name, rmse, paper)
        assert rmse['feedforward_pid'] <= 0.7 * rmse['pid'], (name, rmse)
        assert rmse['feedforward'] <= paper, (name, rmse, paper)


def test_upshift_series_has_no_interlock_violations(demo):
    _, _, results = demo
    upshifts = results['upshifts']
    shifts = upshifts['shifts']
    assert [s['kind'] for s in shifts] == ['upshift', 'downshift'] * 4
    assert [s['torque_nm'] for s in shifts[::2]] == [30.0, 45.0, 60.0, 75.0]
    assert all(s['success'] and s['tie_up_violations'] == 0 for s in shifts)
    assert [s['final_gear'] for s in shifts] == [2, 1] * 4
    assert upshifts['driver_tie_up_samples'] == 0


def test_report_and_plots(demo):
    out, _, results = demo
    report = (out / 'report.md').read_text()
    for heading in ('Identification experiments', 'Identification (DMDc)', 'Sine tracking',
                    'Upshift series'):
        assert heading in report
    assert 'plant profile `paper_bench`' in report
    assert set(results['plots']) == {'fit_gear1', 'fit_gear2', 'tracking_gear1',
                                     'tracking_gear2', 'upshift_series'}
    import matplotlib.image

    for path in results['plots'].values():
        data = Path(path).read_bytes()
        assert data.startswith(PNG_SIGNATURE), path
        image = matplotlib.image.imread(path)
        assert image.shape[0] > 300 and image.shape[1] > 500
        assert f'({Path(path).name})' in report  # linked from the report


def test_a_bad_output_folder_fails_with_one_line(tmp_path, ros_env):
    blocker = tmp_path / 'file'
    blocker.write_text('not a folder')
    run = subprocess.run([sys.executable, '-m', 'mrfdct_ros.demo.cli', '--quick', '--out',
                          str(blocker / 'out')], env=ros_env, capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 1
    assert run.stderr.strip().startswith('demo failed:') and 'file' in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1
