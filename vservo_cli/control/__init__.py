"""THE CONTROLLER: the paper's laws and the servo, which knows only what it believes."""
