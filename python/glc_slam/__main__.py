import sys

from glc_slam.cli import main

sys.exit(main())
