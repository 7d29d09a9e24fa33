"""Built-in aircraft data, installed as the package ``testbed.aircraft`` (package data, read
through :mod:`testbed.common.resources`): the paper wing (``paper-wing.toml`` and its AVL
twin ``paper-wing.avl``) and the JSBSim transport (``transport/transport.xml`` with its
lattice ``transport/transport-vlm.toml``). See docs/aircraft.md."""
