import sys

from mbold.study.runner import main

sys.exit(main())
