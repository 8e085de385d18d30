"""SPH kernels of the RHEO fluid (RHEO_SPEC section 3), compiled only when a scene uses a RHEO style.

Nothing outside the RHEO styles imports this package, so a shell-only scene pays neither numba's
compile time nor memory for it.  Conventions shared by every kernel here:

- arrays are rank-local, rows ``[0, nlocal)`` owned and ``[nlocal, nall)`` ghosts;
- pairs come from the half list ``(start, nbr)`` of the owned rows plus the owned-ghost complement
  ``(start2, nbr2)`` (:meth:`pshell.simulation.Simulation.ghost_pairs`): a half-list pair adds to
  both ends (an end that is a ghost collects a partial sum nothing reads), a complement pair adds to
  its owned end only, so every owned sum is complete without reverse communication;
- sums run over ``r^2 < h^2``, strictly; ``dx = x_i - x_j``.
"""
