"""Write the README's generated blocks from the committed records (``make readme``).

    python docs/readme.py [--preset cpu] [--check]

Replaces the lines between each block's markers with what the records of
``results/<preset>/records`` give today (the tables' own record left out):
``<!-- result-table: ... -->`` ... ``<!-- end result-table -->``, the main table
(``mbold.report.tables.front_markdown``), and ``<!-- verdicts: ... -->`` ...
``<!-- end verdicts -->``, the answer in sentences (``tables.front_sentences``).
``--check`` writes nothing and exits 1 when a block is not the records'
(``tests/test_results.py`` checks the same). ``docs/build.py`` puts the same sentences
on the website's landing page.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BLOCKS = ("result-table", "verdicts")


def records(preset: str, results: Path | None = None) -> list[dict]:
    from mbold.study.records import read_records

    return [r for r in read_records((results or ROOT / "results") / preset) if r.get("notebook") != "tables"]


def blocks(preset: str, results: Path | None = None) -> dict[str, str]:
    """Each generated block of the README, from the records of ``preset``."""
    from mbold.report import tables

    recs = records(preset, results)
    return {"result-table": tables.front_markdown(recs), "verdicts": "\n\n".join(tables.front_sentences(recs)) + "\n"}


def replaced(text: str, name: str, block: str) -> str:
    """``text`` with the lines of the block ``name`` replaced by ``block``."""
    start, end = f"<!-- {name}:", f"<!-- end {name} -->"
    if start not in text or end not in text:
        raise ValueError(f"README.md: no block between {start!r} and {end!r}")
    head = text.index("\n", text.index(start)) + 1
    return text[:head] + block + text[text.index(end):]


def regenerated(text: str, preset: str, results: Path | None = None) -> str:
    for name, block in blocks(preset, results).items():
        text = replaced(text, name, block)
    return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--check", action="store_true", help="exit 1 when a generated block is not the records'")
    args = ap.parse_args(argv)
    readme = ROOT / "README.md"
    text = readme.read_text()
    new = regenerated(text, args.preset)
    if args.check:
        print("README.md: the generated blocks are the records'" if new == text else
              f"README.md: a generated block is not results/{args.preset}'s records': run `make readme`")
        return int(new != text)
    if new != text:
        from mbold.core import cache

        cache.atomic_write_text(readme, new)
    print(f"README.md: blocks {', '.join(BLOCKS)} of results/{args.preset}/records" + ("" if new != text else " (unchanged)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
