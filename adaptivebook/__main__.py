"""``python -m adaptivebook reproduce``: the same as the ``adaptivebook`` console script."""

from .apps.cli import main

raise SystemExit(main())
