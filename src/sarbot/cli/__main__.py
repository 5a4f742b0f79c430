"""``python -m sarbot.cli``: the same as the ``sarbot`` command."""

from sarbot.cli import main

main()
