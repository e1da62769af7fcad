"""``python -m hedgedyn``: the same as the ``hedgedyn`` command (whose entry point is
:func:`run` here: a Ctrl-C while the command line's modules are imported is reported as
anywhere later, by one line and exit status 130)."""

from hedgedyn._native import exit_if_starting_command

try:
    from hedgedyn.cli import run
except KeyboardInterrupt:
    exit_if_starting_command()
    raise

__all__ = ["run"]

if __name__ == "__main__":
    run()
