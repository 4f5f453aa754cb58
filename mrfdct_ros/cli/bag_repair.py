"""mrfdct-bag-repair: make a crashed or truncated MCAP bag readable again, without ROS.

    mrfdct-bag-repair BAG... [-o OUTPUT]

A recorder that was killed leaves an MCAP file without footer and index, and a bag folder
without metadata.yaml; a copy cut short loses its end. The intact records are read up to the
first damaged one and written as a new indexed bag with its metadata.yaml (what
`ros2 bag reindex` does for whole files). In place by default: the damaged files stay beside
the new ones as <name>.damaged, so nothing is lost. A bag that needs no repair is left alone.
Exit code 0 on success, 1 with a one-line reason when nothing can be salvaged, 2 for bad usage.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mrfdct_ros.bags.errors import BagError
from mrfdct_ros.bags.repair import needs_repair, repair_bag

__all__ = ['main']


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='mrfdct-bag-repair', description=__doc__.split('\n\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__.split('\n\n', 2)[2])
    parser.add_argument('bags', nargs='+', type=Path, help='bag folders or .mcap files')
    parser.add_argument('-o', '--output', type=Path, default=None,
                        help='write the repaired bag here instead (one bag only; must not exist)')
    parser.add_argument('--force', action='store_true',
                        help='rewrite a bag even if it looks whole')
    return parser


def main(argv=None) -> int:
    """Repair each bag; print what was kept and lost."""
    args = _parser().parse_args(argv)
    if args.output is not None and len(args.bags) != 1:
        print('mrfdct-bag-repair: error: -o takes one bag', file=sys.stderr)
        return 2
    failed = False
    for bag in args.bags:
        try:
            if not bag.exists():
                raise BagError(f'{bag}: no such bag')
            if not args.force and not needs_repair(bag):
                print(f'{bag}: whole (footer and metadata.yaml present); nothing to do')
                continue
            report = repair_bag(bag, args.output)
        except (BagError, OSError) as exc:
            print(f'mrfdct-bag-repair: error: {exc}', file=sys.stderr)
            failed = True
            continue
        print(report.summary())
        print(f'  repaired bag: {report.output}')
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
