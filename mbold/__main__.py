import sys

from mbold.study import main

sys.exit(main())
