"""The packtherm application: the command line, its subcommands, the 1 Hz sampler, reports."""
