"""``python -m testbed`` = the ``testbed`` command."""

from testbed.cli import entry

entry()
