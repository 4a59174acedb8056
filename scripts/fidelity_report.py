"""Regenerates the tables of docs/FIDELITY.md from the raw data under docs/fidelity/
(issue 24; mjx_explorer.study.fidelity). Each table's metadata (docs/fidelity/*.meta.json)
names its data file, the config that made it and where and when it was made.

  python scripts/fidelity_report.py            # rewrite the sections in place
  python scripts/fidelity_report.py --check    # exit 1 if any section differs from its data
"""

import argparse
import sys

from mjx_explorer.study import fidelity


def main(argv=None) -> int:
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("--check", action="store_true")
  args = ap.parse_args(argv)
  stale = []
  for meta in fidelity.metas():
    text = fidelity.render(meta)
    if args.check:
      if fidelity.read_section(fidelity.DOC, meta["name"]) != text:
        stale.append(meta["name"])
    else:
      fidelity.write_section(fidelity.DOC, meta["name"], text)
      print(f"{fidelity.DOC}: {meta['name']}")
  if stale:
    print(f"{fidelity.DOC}: sections differ from their data: {', '.join(stale)}", file=sys.stderr)
    return 1
  return 0


if __name__ == "__main__":
  sys.exit(main())
