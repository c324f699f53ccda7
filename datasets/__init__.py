"""Built-in robots, targets and scenarios, installed as ``vservo_cli.datasets``."""
