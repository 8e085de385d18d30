"""The RHEO status word, bit for bit as LAMMPS keeps it (``src/RHEO/fix_rheo.h``, RHEO_SPEC 3.1).

One int32 per atom (field ``status`` of the rheo atom styles) holds three groups of bits; each pass
sets and clears only its own group:

* phase, bits 0-1: ``SOLID`` (1); 0 is fluid.  Set by ``set ... rheo/status`` and data files (and
  freezing/melting); ``phase = status & PHASECHECK``.
* surface class, bits 2-5 (exclusive): ``BULK`` 4, ``LAYER`` 8, ``SURFACE`` 16, ``SPLASH`` 32; set by
  surface detection (:mod:`pshell.kernels.surface`) after ``status &= SURFACEMASK``.
* temporary, bits 6-9: ``NO_SHIFT`` 64, ``NO_INTEGRATION`` 128, ``FREEZING`` 256, ``MELTING`` 512;
  LAMMPS clears them (``status &= OPTIONSMASK``) on local and ghost atoms at the start of every
  pre_force of fix rheo.

The masks are LAMMPS's unsigned 32-bit constants as the int32 values that have the same bits (so
``status & SURFACEMASK`` works on int32 arrays and in numba kernels).
"""

SOLID = 1 << 0
PHASECHECK = 0x3
BULK = 1 << 2
LAYER = 1 << 3
SURFACE = 1 << 4
SPLASH = 1 << 5
SURFACECHECK = 0x3C
NO_SHIFT = 1 << 6
NO_INTEGRATION = 1 << 7
FREEZING = 1 << 8
MELTING = 1 << 9
OPTIONSCHECK = 0x3C0


def _int32(bits):
    """The int32 value with the bits of unsigned 32-bit ``bits``."""
    return bits - (1 << 32) if bits >= 1 << 31 else bits


OPTIONSMASK = _int32(0xFFFFFC3F)    # clears the temporary bits 6-9
SURFACEMASK = _int32(0xFFFFFFC3)    # clears the surface class
PHASEMASK = _int32(0xFFFFFFFC)      # clears the phase
