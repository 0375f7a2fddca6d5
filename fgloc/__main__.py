import sys

from fgloc.cli import main

sys.exit(main())
