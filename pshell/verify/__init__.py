"""Verification report of pshell: ``python -m pshell.verify`` regenerates ``docs/verification.md`` and
its plots ``docs/verification/*.png`` from fresh runs.

Modules (each section of the page is one module; every scene is built here, from deck text):

* :mod:`.reference`   -- the independent reference: an RK4 integrator of the relative coordinate of a
  bonded pair at a tiny step and the analytic damped linear oscillator (no pshell code);
* :mod:`.convergence` -- error against run time (two-particle oscillator, breaking pair, oxidized block);
* :mod:`.stability`   -- the stability map over dt*sqrt(2k/mu) and dt*gamma/mu, pair and lattice;
* :mod:`.extremes`    -- extreme cases (tiny and huge eps_c, stiff bonds, coincident atoms, ...);
* :mod:`.lammps_compare` -- the shared LAMMPS decks side by side with LAMMPS's numbers;
* :mod:`.ranks`       -- every example at 1-4 ranks, and the invariant mode (--check);
* :mod:`.common`      -- in-process runs, state gathering, the MPI worker launcher;
* :mod:`.worker`      -- ``mpirun -n N python -m pshell.verify.worker JOBS OUT``: runs jobs collectively;
* :mod:`.report`      -- markdown and plot helpers.
"""
