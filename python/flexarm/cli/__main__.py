"""``python -m flexarm.cli`` is the ``flexarm`` command (as ``python -m flexarm``)."""
import sys

from . import main

sys.exit(main())
