import sys

from taiphero.app.cli import main

sys.exit(main())
