"""``python -m eddy_drake.cli``: the ``eddy-drake`` command."""

from eddy_drake.cli.main import main

raise SystemExit(main())
