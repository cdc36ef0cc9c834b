"""CLI subcommands, one module each (see rigdaq.cli)."""
