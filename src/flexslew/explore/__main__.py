"""``python -m flexslew.explore [SCENARIO] [options]``: the same as ``flexslew explore``."""

from flexslew.cli.explore import main

main()
