"""``python -m warplane`` is the ``warplane`` command."""

from .cli import main

raise SystemExit(main())
