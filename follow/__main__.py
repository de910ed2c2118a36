"""``python -m follow`` is the ``follow`` command."""

from follow.cli import main

raise SystemExit(main())
