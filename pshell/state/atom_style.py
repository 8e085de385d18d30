"""The atom styles pshell knows (``atom_style``) and what each carries."""

# deck words -> pshell's name; the hybrid orders differ in their data-file columns
ATOM_STYLES = {"atomic": "atomic", "bond": "bond", "rheo": "rheo",
               "hybrid rheo bond": "rheo/bond", "hybrid bond rheo": "bond/rheo"}


def has_bonds(style):
    """True for atom styles with bonds (LAMMPS's ``rheo`` style has none)."""
    return style in ("bond", "rheo/bond", "bond/rheo")


def has_phase(style):
    """True for atom styles with a RHEO phase (``set ... rheo/status``, ``fix rheo``)."""
    return style in ("rheo", "rheo/bond", "bond/rheo")
