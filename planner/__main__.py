"""``python -m planner``: the ``tentacle`` command."""

from planner.cli.main import main

raise SystemExit(main())
