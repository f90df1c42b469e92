"""The exit statuses of every command (README "Exit codes")."""

EXIT_OK = 0
EXIT_FAILED = 1  # the run failed (a node died, a check disagreed)
EXIT_USAGE = 2  # a bad command line or parameter
EXIT_DATA = 3  # bad or missing data, named in the message
