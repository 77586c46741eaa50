import sys

from glc_slam.app.cli import main

sys.exit(main())
