"""clutch_core: the bottom layer shared by every other package (no numpy model code, no rclpy).

* :mod:`.config`: the parameter-file loader (YAML -> frozen dataclasses, one-line errors);
* :mod:`.errors`: one error class per concern (config, measured data, bag);
* :mod:`.interface`: the interface dataclasses, the :class:`~.interface.Mode` enum and the
  ``typing.Protocol`` contracts of a thermal model and a controller;
* :mod:`.units`, :mod:`.geometry`: unit conversion and the facing annulus formulas;
* :mod:`.topics`: topic names, message types and row layout of the node graph.
"""
