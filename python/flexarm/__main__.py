"""``python -m flexarm`` is the ``flexarm`` command."""
import sys

from .cli import main

sys.exit(main())
