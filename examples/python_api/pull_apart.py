"""Pull a chain of shell-bonded atoms apart from Python and watch the bonds break.

Run from this folder:  ../../.venv/bin/python pull_apart.py
                  or:  mpirun -n 2 ../../.venv/bin/python -m mpi4py pull_apart.py
(``-m mpi4py`` aborts every rank if one raises an unexpected exception, so nothing hangs.)
"""

import numpy as np

import pshell

DECK = """
units          lj
atom_style     bond
boundary       f f f
region         box block -2 12 -2 2 -2 2
create_box     1 box bond/types 1
mass           1 1.0
pair_style     zero 1.5
pair_coeff     * *
bond_style     rheo/shell t/form 0.5 store/local brk 50 id1 id2 time x log broken_pull.h5
bond_coeff     1 1.0 0.1 0.0
fix            1 all nve
timestep       0.01
thermo         100
thermo_style   custom step bonds ke
"""

with pshell.Simulation(log="none", screen=False) as sim:
    sim.commands_string(DECK)
    sim.commands_list([f"create_atoms 1 single {i} 0 0" for i in range(10)])   # a chain, ids 1..10
    sim.commands_list([f"create_bonds single/bond 1 {i} {i + 1}" for i in range(1, 10)])

    # the two end atoms are pulled at constant speed (no force acts on them); gathered arrays are
    # sorted by atom id, so row 0 is atom 1 and row 9 atom 10
    sim.commands_list(["group ends id 1 10", "fix 2 ends setforce 0 0 0"])
    v = None
    if sim.rank == 0:
        v = np.zeros((sim.natoms, 3))
        v[0, 0], v[-1, 0] = -0.02, 0.02
    sim.scatter("v", v)

    for chunk in range(4):
        sim.run(500)
        bonds = sim.bonds()                        # gathered on rank 0
        if sim.rank == 0:
            live = bonds[bonds["type"] > 0]
            print(f"step {sim.step}: {len(live)} bonds left, longest r0 "
                  f"{live['r0'].max() if len(live) else 0:.4f}, KE {sim.last_thermo()['KinEng']:.6f}")

    # rank-local, zero copy: this rank's owned atoms
    print(f"rank {sim.rank} owns atoms {sim.local('id').tolist()}")

    records = sim.broken_bonds()                   # numpy structured array on rank 0
    if sim.rank == 0:
        for r in records:
            print(f"bond {r['id1']}-{r['id2']} broke at step {r['step']} (time {r['time']:.4g}) at x = {r['x']:.4f}")
