"""``python -m eddy_drake.cli``: the ``eddy-drake`` command."""

from eddy_drake.cli.main import main

if (
    __name__ == "__main__"
):  # importing the module (a docs or API tool walking the package) runs nothing
    raise SystemExit(main())
