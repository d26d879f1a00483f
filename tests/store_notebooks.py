"""Stores the executed smoke notebooks that the nbval tests compare against.

Runs the a3 and a1 notebooks of the smoke preset for every task (seed 0) through the
study's runner, into ``results/nbval/`` (ignored by git) with an empty cache and
one thread, and copies each executed notebook to ``tests/notebooks/`` with a
first cell that moves the kernel to the checkout's root (nbval starts it in the
notebook's folder). Run it after changing what those notebooks print in their
``# NBVAL_CHECK_OUTPUT`` cells:

    make nbval-store
"""
import os
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ("a3_environments", "a1_distance")
TO_ROOT = ("# NBVAL_IGNORE_OUTPUT\n"
           "import os, pathlib\n"
           "here = pathlib.Path.cwd()\n"
           "os.chdir(next(p for p in (here, *here.parents) if (p / 'params').is_dir() and (p / 'mbold').is_dir()))")


def main() -> None:
    os.environ["MBOLD_CACHE"] = tempfile.mkdtemp(prefix="mbold-nbval-")
    os.environ["OMP_NUM_THREADS"] = "1"
    sys.path.insert(0, str(ROOT))
    import nbformat

    from mbold.study.runner import Study

    results = ROOT / "results" / "nbval"
    shutil.rmtree(results, ignore_errors=True)
    Study(results=results).run("smoke", list(NOTEBOOKS), seeds=[0], progress=False)
    out = ROOT / "tests" / "notebooks"
    out.mkdir(exist_ok=True)
    for old in out.glob("*.ipynb"):
        old.unlink()
    for path in sorted((results / "smoke" / "notebooks").glob("*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        for cell in nb.cells:  # only the checked cells' outputs are compared: keep just those
            if cell.cell_type == "code" and "NBVAL_CHECK_OUTPUT" not in cell.source:
                cell.outputs = []
        nb.cells.insert(0, nbformat.v4.new_code_cell(TO_ROOT))
        steady(nb)
        nbformat.write(nb, out / path.name)
        print(f"stored {out / path.name}")


def steady(nb) -> None:
    """Leave out what changes from one execution to the next and is not compared
    (times, random cell ids, papermill's record of the run), so that storing again
    changes the stored files only where a checked output changed. The execution
    counts stay: nbval takes a cell without one for a cell that never ran."""
    nb.metadata.pop("papermill", None)
    for i, cell in enumerate(nb.cells):
        cell.id = f"cell-{i}"
        cell.metadata.pop("execution", None)
        cell.metadata.pop("papermill", None)


if __name__ == "__main__":
    main()
