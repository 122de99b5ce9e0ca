"""Sub-commands of the ``castor-tsypkin`` CLI; one module per command."""
__all__: list = []
