"""Styles by LAMMPS name (see :mod:`pshell.styles.base` for the registry)."""

from . import bond_rheo_shell, computes, dumps, fix_integrate, fix_rheo, pair  # noqa: F401
