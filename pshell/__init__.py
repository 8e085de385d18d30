"""pshell: MPI particle code for breakable, time-formed rheo/shell bonds."""
__version__ = "0.1.0"
