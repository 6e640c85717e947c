"""``python -m handsyn`` runs the command line."""
import sys

from handsyn.cli.main import main

sys.exit(main())
