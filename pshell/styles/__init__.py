"""Styles by LAMMPS name (see :mod:`pshell.styles.base` for the registry)."""

from . import bond_rheo_shell, computes, dumps, fix_ave_time, fix_integrate, fix_print, fix_rheo, pair  # noqa: F401
