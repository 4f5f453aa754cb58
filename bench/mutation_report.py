"""Mutation score per module from the last `mutmut run` (issue #17 item 5).

`make mutation` runs mutmut (setup.cfg [mutmut]: driver/, control/ and ident/dmdc.py against
their ROS-free unit tests) and then this script. A mutant counts as killed when a test failed
(or timed out) with it; "no test" mutants (code no unit test reaches) count as survivors.
Mutants judged equivalent (they cannot change behaviour) are listed, each with its reason, in
bench/mutation_equivalent.txt (`name  reason`) and leave the denominator.

.venv/bin/python bench/mutation_report.py [--mutants mutants] [--survivors MODULE]
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
KILLED = {1, 3, -24, 24, 36, 152}  # a test failed, or the run timed out (mutmut's codes)
SURVIVED, NO_TESTS = 0, 33


def equivalent_mutants(path: Path) -> dict[str, str]:
    """{mutant name: reason} from the equivalents file (blank lines and # comments skipped)."""
    if not path.exists():
        return {}
    found = {}
    for line in path.read_text().splitlines():
        line = line.strip()
        if line and not line.startswith('#'):
            name, _, reason = line.partition(' ')
            found[name] = reason.strip()
    return found


def module_results(mutants: Path) -> dict[str, dict[str, int]]:
    """{module: {mutant name: exit code}} from mutmut's .meta files."""
    results = {}
    for meta in sorted(mutants.glob('mrfdct_ros/**/*.py.meta')):
        codes = json.loads(meta.read_text())['exit_code_by_key']
        if codes:
            module = str(meta.relative_to(mutants)).removesuffix('.meta')
            results[module] = codes
    return results


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--mutants', type=Path, default=REPO / 'mutants')
    parser.add_argument('--equivalent', type=Path,
                        default=REPO / 'bench' / 'mutation_equivalent.txt')
    parser.add_argument('--survivors', metavar='MODULE',
                        help='list the surviving mutants of modules whose path contains this')
    args = parser.parse_args(argv)
    results = module_results(args.mutants)
    if not results:
        print(f'no mutmut results under {args.mutants}: run `make mutation` first',
              file=sys.stderr)
        return 1
    equivalent = equivalent_mutants(args.equivalent)
    print('| module | mutants | killed | survived | no test | equivalent | score |')
    print('|---|---:|---:|---:|---:|---:|---:|')
    totals: dict[str, Counter] = {}
    for module, codes in results.items():
        count = Counter()
        for name, code in codes.items():
            if name in equivalent:
                count['equivalent'] += 1
            elif code in KILLED:
                count['killed'] += 1
            elif code == NO_TESTS:
                count['no_test'] += 1
            elif code == SURVIVED:
                count['survived'] += 1
            else:
                count['other'] += 1
        group = module.split('/')[1] if module.count('/') > 1 else module
        totals.setdefault(group, Counter()).update(count)
        print(_row(module, len(codes), count))
        if args.survivors and args.survivors in module:
            for name, code in sorted(codes.items()):
                if code in (SURVIVED, NO_TESTS) and name not in equivalent:
                    print(f'    {"no test " if code == NO_TESTS else "survived"} {name}')
    for group, count in totals.items():
        print(_row(f'**{group}**', sum(count.values()), count))
    return 0


def _row(label: str, total: int, count: Counter) -> str:
    judged = count['killed'] + count['survived'] + count['no_test'] + count['other']
    score = 100.0 * count['killed'] / judged if judged else float('nan')
    return (f"| {label} | {total} | {count['killed']} | {count['survived']} | "
            f"{count['no_test']} | {count['equivalent']} | {score:.1f} % |")


if __name__ == '__main__':
    sys.exit(main())
