"""The sample bags in bags/ are small, documented, and identify out of the box."""

from pathlib import Path

import pytest

from mrfdct_ros.bags.reader import read_series
from mrfdct_ros.cli.identify import main as identify

BAGS = Path(__file__).resolve().parents[2] / 'bags'
EXPECTED = ['gear1_excitation', 'gear2_excitation', 'gear1_sine_0p5hz', 'gear1_sine_1hz',
            'gear1_sine_2hz', 'gear2_sine_1hz', 'gear2_sine_1p5hz', 'gear2_sine_2hz',
            'gear2_sine_2p5hz', 'upshift_series']


@pytest.mark.parametrize('name', EXPECTED)
def test_each_bag_is_small_documented_and_readable(name):
    bag = BAGS / name
    assert sum(f.stat().st_size for f in bag.iterdir()) < 2_000_000
    assert name in (BAGS / 'README.md').read_text()
    series = read_series(bag, {'torque': '/bench/measurement:output_torque_nm'})
    t, torque = series['torque']
    assert len(t) > 2000 and torque.max() > 40.0


def test_identify_from_the_sample_bags(tmp_path, capsys):
    code = identify([str(BAGS / 'gear1_excitation'), '--spec', 'gear1_forward_best',
                     '--hold-out', *(str(BAGS / f'gear1_sine_{f}') for f in ('0p5hz', '1hz',
                                                                             '2hz')),
                     '-o', str(tmp_path / 'model.yaml'), '--min-fit', '80'])
    assert code == 0, capsys.readouterr()
    assert (tmp_path / 'model.yaml').is_file()
    assert 'gear1_sine_2hz' in capsys.readouterr().out
