import sys

from taiphero.cli import main

sys.exit(main())
