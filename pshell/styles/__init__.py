"""Styles by LAMMPS name (see :mod:`pshell.styles.base` for the registry)."""

from . import (bond_rheo_shell, compute_temp, computes, dumps, fix_ave_time, fix_integrate, fix_print,  # noqa: F401
               fix_rheo, pair)
