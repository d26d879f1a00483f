"""Write the README's result table from the committed records (``make readme``).

    python docs/readme.py [--preset cpu] [--check]

Replaces the lines between ``<!-- result-table: ... -->`` and ``<!-- end result-table -->``
with ``mbold.report.tables.front_markdown`` of ``results/<preset>/records`` (the tables'
own record left out). ``--check`` writes nothing and exits 1 when the README's table
is not the records' (``tests/test_results.py`` checks the same).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
START, END = "<!-- result-table:", "<!-- end result-table -->"


def table(preset: str) -> str:
    from mbold.report import tables
    from mbold.study.records import read_records

    records = [r for r in read_records(ROOT / "results" / preset) if r.get("notebook") != "tables"]
    return tables.front_markdown(records)


def replaced(text: str, block: str) -> str:
    """``text`` with the result table's lines replaced by ``block``."""
    if START not in text or END not in text:
        raise ValueError(f"README.md: no result table between {START!r} and {END!r}")
    head = text.index("\n", text.index(START)) + 1
    return text[:head] + block + text[text.index(END):]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--check", action="store_true", help="exit 1 when the README's table is not the records'")
    args = ap.parse_args(argv)
    readme = ROOT / "README.md"
    text = readme.read_text()
    new = replaced(text, table(args.preset))
    if args.check:
        print("README.md: the result table is the records'" if new == text else
              f"README.md: the result table is not results/{args.preset}'s records': run `make readme`")
        return int(new != text)
    if new != text:
        from mbold.core import cache

        cache.atomic_write_text(readme, new)
    print(f"README.md: result table of results/{args.preset}/records" + ("" if new != text else " (unchanged)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
