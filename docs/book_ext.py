"""Helpers of the course book's Sphinx configuration (docs/conf.py), in a module so Sphinx can pickle them."""


def jupyterlab_heading_id(text: str) -> str:
    """A heading's anchor as JupyterLab makes it: its text with spaces -> '-', case kept (``E17`` -> ``E17``).

    Links such as ``../ERRATA.md#E17`` then scroll to the entry both in JupyterLab and in the book
    (MyST's default, GitHub's lower-case slug ``e17``, does not match JupyterLab's ``E17``).
    """
    return text.strip().replace(" ", "-")
