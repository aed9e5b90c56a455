"""The one exception users of slosh_pin need to catch."""


class SloshModelError(ValueError):
    """Bad model or bad input: the message names the file, the element and the offending value."""
