import sys

from swarmcomm.cli import main

sys.exit(main())
