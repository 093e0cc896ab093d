"""`python -m app ...` is the same program as the `teachcell` console script."""

from app.cli import main

raise SystemExit(main())
