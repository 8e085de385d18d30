"""Styles by LAMMPS name (see :mod:`pshell.styles.base` for the registry)."""

from . import (bond_rheo_shell, compute_temp, computes, dump_gsd, dumps, fix_ave_time, fix_integrate,  # noqa: F401
               fix_print, fix_rheo, pair)
