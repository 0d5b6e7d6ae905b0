"""`python -m igx` is the same as `igx`."""

from igx.cli import main

main()
