"""The ``designkit`` command line (typer); thin: parses, calls the library, prints."""
