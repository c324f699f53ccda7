"""`python -m vservo_cli` runs the `vservo` command."""

from vservo_cli.cli.main import main

main()
