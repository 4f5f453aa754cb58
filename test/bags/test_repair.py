"""mrfdct-bag-repair and the reader's salvage of crashed or truncated MCAP bags."""

import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from mrfdct_ros.bags.reader import BagError, BagSalvageWarning, read_series
from mrfdct_ros.bags.repair import needs_repair, repair_bag

REPO = Path(__file__).resolve().parents[2]
CLI = Path(sys.prefix) / 'bin' / 'mrfdct-bag-repair'
SAMPLE = REPO / 'bags' / 'gear1_excitation'
FIELDS = {'k': '/bench/measurement:sample_index'}


def truncated(tmp_path, fraction, keep_metadata=True):
    bag = tmp_path / 'cut'
    shutil.copytree(SAMPLE, bag)
    (mcap,) = bag.glob('*.mcap')
    with mcap.open('r+b') as stream:
        stream.truncate(int(mcap.stat().st_size * fraction))
    if not keep_metadata:
        (bag / 'metadata.yaml').unlink()
    return bag


def run(*args):
    return subprocess.run([str(CLI), *map(str, args)], capture_output=True, text=True,
                          timeout=120)


def test_a_bag_cut_in_the_middle_is_repaired_in_place_and_loses_only_its_end(tmp_path):
    whole = read_series(SAMPLE, FIELDS)['k'][1]
    bag = truncated(tmp_path, 0.5, keep_metadata=False)
    assert needs_repair(bag) and not needs_repair(SAMPLE)
    result = run(bag)
    assert result.returncode == 0, result.stderr
    assert 'the file ended early' in result.stdout and 'bytes after the last intact' in \
        result.stdout
    names = sorted(p.name for p in bag.iterdir())
    assert names == ['cut.mcap', 'gear1_excitation.mcap.damaged', 'metadata.yaml']
    kept = read_series(bag, FIELDS)['k'][1]
    assert 0.3 * len(whole) < len(kept) < 0.5 * len(whole)
    np.testing.assert_array_equal(kept, whole[:len(kept)])  # the intact start, exactly
    assert run(bag).stdout.startswith(f'{bag}: whole')      # nothing more to do


def test_the_reader_salvages_a_truncated_bag_with_a_warning_and_leaves_it_alone(tmp_path):
    bag = truncated(tmp_path, 0.7)
    before = sorted((p.name, p.stat().st_size) for p in bag.iterdir())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        kept = read_series(bag, FIELDS)['k'][1]
    (warning,) = [w for w in caught if issubclass(w.category, BagSalvageWarning)]
    assert 'kept' in str(warning.message) and 'lost' in str(warning.message)
    assert len(kept) > 0
    assert sorted((p.name, p.stat().st_size) for p in bag.iterdir()) == before


def test_repair_to_another_folder_and_refusals_in_one_line(tmp_path):
    bag = truncated(tmp_path, 0.6)
    out = tmp_path / 'repaired'
    assert run(bag, '-o', out).returncode == 0
    assert (out / 'metadata.yaml').exists() and len(read_series(out, FIELDS)['k'][1]) > 0
    result = run(bag, '-o', out)  # never overwrites
    assert result.returncode == 1 and 'already exists' in result.stderr
    (tmp_path / 'e').mkdir()
    empty = truncated(tmp_path / 'e', 0.001)
    result = run(empty)
    assert result.returncode == 1 and 'nothing to salvage' in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and 'Traceback' not in result.stderr
    assert (empty / 'gear1_excitation.mcap').exists()  # left as it was
    assert run(bag, bag, '-o', out).returncode == 2


def test_a_bare_mcap_file_becomes_a_bag_folder(tmp_path):
    (mcap,) = SAMPLE.glob('*.mcap')
    bare = tmp_path / 'run.mcap'
    shutil.copy(mcap, bare)
    with bare.open('r+b') as stream:
        stream.truncate(bare.stat().st_size // 2)
    report = repair_bag(bare)
    assert report.output == tmp_path / 'run' and (tmp_path / 'run.mcap.damaged').exists()
    assert len(read_series(tmp_path / 'run', FIELDS)['k'][1]) == report.topics[
        '/bench/measurement']
    with pytest.raises(BagError, match='no such bag'):
        repair_bag(tmp_path / 'missing')
