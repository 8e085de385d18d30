"""Screen/log output, thermo, dumps and the broken-bond log."""
