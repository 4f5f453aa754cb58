"""Current programs of the excitation node (config/data/excitation.yaml)."""

import numpy as np
import pytest

from mrfdct_ros.ident.excitation import ProgramError, load_programs, sine_current
from mrfdct_ros.paths import find_data


def test_shipped_programs_cover_both_gears_and_the_paper_frequencies():
    programs = load_programs(find_data('config/data/excitation.yaml'))
    for gear, frequencies in ((1, ('0p5hz', '1hz', '2hz')), (2, ('1hz', '1p5hz', '2hz', '2p5hz'))):
        excitation = programs[f'gear{gear}_excitation']
        assert excitation.clutch == gear
        assert np.all(excitation.currents_a[:, 2 - gear] == 0.0)  # the other clutch rests
        assert 1.0 < excitation.currents_a[:, gear - 1].max() <= 2.0
        for label in frequencies:
            assert programs[f'gear{gear}_sine_{label}'].clutch == gear


def test_sine_program_rises_from_rest_then_starts_at_its_trough():
    t = np.arange(2000) * 0.001
    current = sine_current(2.0, 1.5, 0.6, 0.9, lead_in_s=0.5)
    assert len(current) == 2500
    assert current[0] == 0.0  # from rest: the bench is at zero before a program
    assert np.all(np.diff(current[:500]) > 0)
    np.testing.assert_allclose(current[500:], 0.9 - 0.6 * np.cos(2 * np.pi * 1.5 * t))
    # no step anywhere, the join at the trough included: the steepest change is the sine's
    assert np.abs(np.diff(current)).max() < 0.6 * 2 * np.pi * 1.5 * 0.001 * 1.01


@pytest.mark.parametrize('entry, message', [
    ('{type: sine, clutch: 3, duration_s: 1}', 'clutch must be 1 or 2, got 3'),
    ('{type: sine, clutch: 1, duration_s: 0}', 'duration_s must be positive'),
    ('{type: sine, clutch: 1, duration_s: 1, frequency_hz: fast, amplitude_a: 1, bias_a: 1}',
     "frequency_hz must be a number, got 'fast'"),
    ('{type: square, clutch: 1, duration_s: 1}', "type 'square' is not"),
])
def test_bad_programs_name_file_program_and_field(tmp_path, entry, message):
    path = tmp_path / 'programs.yaml'
    path.write_text(f'programs:\n  broken: {entry}\n')
    with pytest.raises(ProgramError, match='programs.yaml: program broken: ') as info:
        load_programs(path)
    assert message in str(info.value)


def test_a_file_without_programs_is_refused(tmp_path):
    path = tmp_path / 'empty.yaml'
    path.write_text('scenarios: {}\n')
    with pytest.raises(ProgramError, match='empty.yaml: no programs'):
        load_programs(path)
