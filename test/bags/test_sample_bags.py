"""The sample bags in bags/ are small, documented, and identify out of the box."""

from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader

from mrfdct_ros.bags.reader import read_series
from mrfdct_ros.bags.writer import BagWriter
from mrfdct_ros.cli.identify import main as identify
from mrfdct_ros.ident import LinearModel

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


def split_upshift_series(out: Path) -> tuple[Path, Path]:
    """bags/upshift_series as two bags, by torque group: train and held out.

    Groups 1 and 4 (30, 75 N*m) train, 2 and 3 (45, 60 N*m) are held out; every message is
    copied as recorded (CDR bytes).
    """
    bag = BAGS / 'upshift_series'
    t, torque = read_series(bag, {'T': '/bench/torque_reference:torque_nm'},
                            time_source='log')['T']
    edges = np.r_[-np.inf, t[1:][np.diff(torque) != 0] * 1e9, np.inf]  # group starts, ns
    assert len(edges) == 3 + 2  # four groups: three steps between them
    train, held = out / 'upshift_train', out / 'upshift_held'
    with Reader(bag) as reader, BagWriter(train) as a, BagWriter(held) as b:
        for connection, ns, raw in reader.messages():
            group = int(np.searchsorted(edges, ns, side='right')) - 1
            (a if group in (0, 3) else b).write(connection.topic, connection.msgtype, ns, raw)
    return train, held


def test_the_shift_specs_identify_both_clutches_from_a_shift_bag(tmp_path, capsys):
    """Issue #15 item 7: the paper's case 3, both currents in (forward) or out (inverse)."""
    train, held = split_upshift_series(tmp_path)

    def fit(spec, spec_file=None):
        out = tmp_path / f'{spec}.yaml'
        code = identify([str(train), '--spec', spec, '--hold-out', str(held), '-o', str(out),
                         '--no-progress'] + (['--spec-file', str(spec_file)] if spec_file
                                             else []))
        assert code == 0, capsys.readouterr()
        model = LinearModel.load(out)
        return model, next(f for f in model.fits if f['held_out'])

    forward, forward_held = fit('shift_forward')
    assert forward.spec.gear == 0 and forward.spectral_radius < 1.0
    # held out 87.2 % (RMSE 0.98 N*m) here; the torque dips of every handover included
    assert forward_held['fit_percent'] > 80.0 and forward_held['rmse'] < 1.5, forward_held
    # the same structure on clutch 1 alone cannot follow the torque through a shift
    specs = yaml.safe_load((BAGS.parent / 'config' / 'data' / 'model_specs.yaml').read_text())
    one_clutch = dict(specs['shift_forward'], inputs=specs['shift_forward']['inputs'][:1])
    (tmp_path / 'one_clutch.yaml').write_text(yaml.safe_dump({'clutch1_only': one_clutch}))
    _, one_clutch_held = fit('clutch1_only', tmp_path / 'one_clutch.yaml')
    assert forward_held['rmse'] < 0.2 * one_clutch_held['rmse'], (forward_held,
                                                                  one_clutch_held)

    inverse, inverse_held = fit('shift_inverse')
    assert inverse.state_names == ['clutch1_current_a', 'clutch2_current_a']
    assert '/bench/torque_reference:clutch1_torque_nm' in \
        ' '.join(inverse.provenance['source_topics'])
    # held out 90.7 % and 89.5 % per current here
    assert min(inverse_held['output_fit_percent']) > 80.0, inverse_held
    assert inverse.spectral_radius < 1.0
