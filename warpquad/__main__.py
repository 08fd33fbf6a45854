"""python -m warpquad: the CLI."""

from .cli import main

raise SystemExit(main())
