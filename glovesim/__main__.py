"""`python -m glovesim` is the `glovesim` command."""

from glovesim.cli import main

raise SystemExit(main())
