"""The user's side: the command line, the live page, one exit-code ladder."""
