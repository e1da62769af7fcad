"""``python -m hedgedyn``: the same as the ``hedgedyn`` command."""

from hedgedyn.cli import run

if __name__ == "__main__":
    run()
