"""``python -m htjax`` runs the command-line interface."""

from htjax.cli import main

raise SystemExit(main())
