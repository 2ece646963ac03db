"""The one exception type for user mistakes; the CLI prints it as one line and exits 2."""


class RigvalError(Exception):
    """A user mistake (missing file, bad value, bad file content): say what and where."""
