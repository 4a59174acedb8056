"""Regenerates the tables of docs/ that come from committed raw results (issue 26 item 5;
mjx_explorer.study.doc_tables). Each table's meta (docs/tables/NAME.meta.json) names its
document, data, the command that made the data and where, when and at what scale.

  python scripts/doc_tables.py            # rewrite the sections in place
  python scripts/doc_tables.py --check    # exit 1 if any section differs from its data
"""

import argparse
import sys

from mjx_explorer.study import doc_tables


def main(argv=None) -> int:
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("--check", action="store_true")
  args = ap.parse_args(argv)
  if args.check:
    stale = doc_tables.stale()
    if stale:
      print(f"sections differ from their data: {', '.join(stale)} "
            "(run python scripts/doc_tables.py)", file=sys.stderr)
      return 1
    return 0
  for line in doc_tables.write_all():
    print(line)
  return 0


if __name__ == "__main__":
  sys.exit(main())
