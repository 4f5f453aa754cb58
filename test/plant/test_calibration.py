"""The paper_bench profile meets each calibration target (docs/plant_calibration.md).

Each target is its own test, so a failure names the one missed. The hysteretic stress
profile is measured too: it misses the paper's targets, which shows the measurement can
fail and that the profile choice reaches the physics.
"""

from dataclasses import replace

import pytest

from mrfdct_ros.plant import PlantParams, plant_profile
from mrfdct_ros.plant.calibration import measure


@pytest.fixture(scope='module')
def paper_bench():
    return measure(plant_profile('paper_bench').params).by_name()


TARGET_GROUPS = ['idle torque', 'torque at i_max', 'paper structure', 'best structure',
                 'loop width at 1 Hz', 'loop widening']


@pytest.mark.parametrize('group', TARGET_GROUPS)
def test_paper_bench_meets_its_calibration_targets(paper_bench, group):
    targets = [t for name, t in paper_bench.items() if group in name]
    assert targets, f'no target named {group!r}'
    missed = [t.line() for t in targets if not t.passed]
    assert not missed, '\n'.join(missed)


def test_the_targets_cover_every_history_gear_and_test_sine(paper_bench):
    idle = [n for n in paper_bench if n.startswith('idle torque')]
    assert len(idle) == 8  # rest, two holds, two sine sets, three shift profiles
    sines = {n.split()[2] for n in paper_bench if n.startswith('paper structure')}
    assert sines == {'gear1_sine_0p5hz', 'gear1_sine_1hz', 'gear1_sine_2hz', 'gear2_sine_1hz',
                     'gear2_sine_1p5hz', 'gear2_sine_2hz', 'gear2_sine_2p5hz'}


def test_the_hysteretic_profile_misses_the_paper_targets():
    report = measure(plant_profile('hysteretic').params).by_name()
    assert report['idle torque at rest, N*m'].measured > 10  # 3.5 N*m drag per clutch
    assert not report['idle torque after a 2 A hold on clutch 1, N*m'].passed
    assert report['paper structure gear1_sine_1hz fit, %'].measured < 70


def test_remanence_alone_breaks_the_idle_target():
    # only the hysteresis amplitude of the stress profile: drag stays calibrated
    report = measure(replace(PlantParams(), bouc_wen_a=0.7)).by_name()
    assert report['idle torque at rest, N*m'].passed
    assert not report['idle torque after a 2 A hold on clutch 1, N*m'].passed
