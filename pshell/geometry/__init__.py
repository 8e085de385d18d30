"""Pure geometry behind the deck commands ``lattice``, ``region`` and ``create_atoms``.

:mod:`pshell.geometry.lattice` parses ``lattice`` arguments and generates lattice
points inside a box; :mod:`pshell.geometry.region` parses ``region`` arguments and
tests points against block, sphere and cylinder regions and gives the surface contacts of block
and sphere regions (``fix wall/region``).  Everything is in box
units (the length unit of the ``units`` style), uses numpy only and knows nothing
about MPI: the caller passes its own sub-box to ``Lattice.points_in_box``.
"""
