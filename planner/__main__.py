"""``python -m planner``: the ``tentacle`` command."""

from planner.cli import main

raise SystemExit(main())
