"""What the benchmarks' command lines share: where a benchmark writes its record, and the
hidden ``--worker CASE`` with which a benchmark that runs each case in a process of its own
calls itself. Only the standard library: a worker's imports are part of what it measures."""
import argparse
from pathlib import Path

OUT = Path(__file__).resolve().parents[1] / "results" / "benchmarks"


def parser(doc: str, name: str, cases: tuple = ()) -> argparse.ArgumentParser:
    """The arguments of the benchmark ``name`` (its module docstring ``doc``): ``--out``
    (``results/benchmarks/<name>.json``) and, given ``cases``, ``--worker``."""
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--out", default=str(OUT / f"{name}.json"))
    if cases:
        ap.add_argument("--worker", choices=cases, help=argparse.SUPPRESS)
    return ap


def arguments(doc: str, name: str, cases: tuple, worker, option: str, kind: type, default):
    """The parsed arguments of a benchmark whose cases each run in a process of their own,
    with its one ``option`` (``--seconds``, ``--updates``); None once a ``--worker CASE``
    call has printed what ``worker(CASE, option's value)`` measured."""
    ap = parser(doc, name, cases)
    ap.add_argument(option, type=kind, default=default)
    args = ap.parse_args()
    if args.worker:
        print(worker(args.worker, getattr(args, option.lstrip("-"))))
        return None
    return args
