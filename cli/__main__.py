"""`python -m reprise.cli`: the command line, as the `reprise` script runs it."""

from reprise.cli.main import main

raise SystemExit(main())
