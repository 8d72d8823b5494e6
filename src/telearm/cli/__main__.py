"""``python -m telearm.cli``: the same as the ``telearm`` command."""

from telearm.cli import main

raise SystemExit(main())
