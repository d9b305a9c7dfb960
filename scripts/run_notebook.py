"""Executes a notebook in its own folder and fails on the first cell error.

    python scripts/run_notebook.py examples/notebooks/permeability.ipynb [--write]

With --write the executed notebook (outputs included) replaces the file.
"""

import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient


def main() -> int:
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    if len(args) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    path = Path(args[0]).resolve()
    nb = nbformat.read(path, as_version=4)
    start = time.perf_counter()
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(path.parent)}}).execute()
    print(f"{path.name}: {len(nb.cells)} cells executed in {time.perf_counter() - start:.1f} s")
    if "--write" in sys.argv:
        nbformat.write(nb, path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
