"""Command-line interface ``ascurve`` (placeholder until the core lands)."""


def main(argv=None):
    """Run the ``ascurve`` command line."""
    raise SystemExit('ascurve: not implemented yet')
