"""One module per `flow` subcommand; each only parses arguments and calls the library."""
