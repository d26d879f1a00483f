"""``python -m mbold.system``: this machine as the study sees it (``mbold.study.machine``)."""
import sys

from mbold.study.machine import main

if __name__ == "__main__":
    sys.exit(main())
