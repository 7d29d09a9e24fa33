"""Built-in aircraft data, installed as the package ``testbed.aircraft`` (package data, read
through :mod:`testbed.common.resources`): the paper wing (``paper-wing.toml`` and its AVL
twin ``paper-wing.avl``) and the JSBSim transport (``transport/transport.xml`` with its
lattice ``transport/transport-vlm.toml``), a Cessna 172 deck written here
(``c172/c172.avl``) and AVL 3.40's own 737-800 sample deck with its airfoil file
(``b737/b737.avl``, ``b737/a1.dat``: GPL-2, not MIT, ``b737/NOTICE``). See
docs/aircraft.md."""
