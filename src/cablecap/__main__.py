"""``python -m cablecap``: the command line, as the ``cablecap`` console script."""

from .cli import main

main()
