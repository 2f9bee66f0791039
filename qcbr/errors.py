"""The one error type a user of the library can cause (bad label, bad file, bad parameter)."""


class QcbrError(ValueError):
    """A mistake in the input; its message is one line that names what is wrong and where."""
