"""``python -m caver_cli`` runs the CLI."""

from caver_cli.cli import main

raise SystemExit(main())
