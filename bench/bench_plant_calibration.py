"""The plant profile's calibration targets (docs/plant_calibration.md), measured beside each goal.

.venv/bin/python bench/bench_plant_calibration.py [--profile paper_bench|hysteretic]
    [--out out/bench/plant_calibration_<profile>.json]

Exit 0 when every target is met, 1 otherwise (the hysteretic stress profile misses several
by design).
"""

import argparse
import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

from mrfdct_ros.plant import DEFAULT_PROFILE, PROFILES, plant_profile
from mrfdct_ros.plant.calibration import measure

REPO = Path(__file__).resolve().parents[1]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--profile', choices=sorted(PROFILES), default=DEFAULT_PROFILE)
    parser.add_argument('--out', default=None)
    args = parser.parse_args(argv)
    profile = plant_profile(args.profile)
    start = time.perf_counter()
    report = measure(profile.params)
    seconds = time.perf_counter() - start
    print(f'plant profile {profile.name}: {profile.summary}')
    print(f'{"target":<56} {"measured":>8}   {"required":<10} verdict')
    for target in report.targets:
        print(target.line())
    missed = [t.name for t in report.targets if not t.passed]
    print(f'{len(report.targets) - len(missed)} of {len(report.targets)} targets met '
          f'({seconds:.1f} s)')
    out = Path(args.out or REPO / 'out' / 'bench' / f'plant_calibration_{profile.name}.json')
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({'profile': profile.name, 'passed': report.passed,
                               'targets': [asdict(t) for t in report.targets]}, indent=1))
    print(f'wrote {out}')
    return 0 if report.passed else 1


if __name__ == '__main__':
    sys.exit(main())
