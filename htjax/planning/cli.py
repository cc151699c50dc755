"""CLI verbs of the planning layer (``htjax ltl``, ``htjax plan``)."""


def add_parser(sub) -> None:
    """Register the planning verbs on the ``htjax`` sub-parser collection."""
