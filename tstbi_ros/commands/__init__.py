"""The command-line commands, one module each: ``register(subparsers)`` adds its parser,
``run(args)`` runs it and returns the exit status."""
