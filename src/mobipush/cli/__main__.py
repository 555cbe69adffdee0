"""``python -m mobipush.cli``: the ``mobipush`` command."""

from mobipush.cli import main

main()
