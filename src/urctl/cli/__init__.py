"""The ``urctl`` command line."""
