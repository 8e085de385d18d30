#!/usr/bin/env bash
# Bring up a one-node SLURM on this machine and run pshell's job scripts under it (docs/jobs.md).
#
#   tools/slurm_local.sh [WORKDIR]         (as root, on Debian; WORKDIR default /tmp/pshell-slurm)
#
# What it does:
#   1. installs slurm-wlm and munge with apt-get if slurmctld is missing;
#   2. enters a new network namespace holding only the loopback interface, so the daemons' ports
#      (6817/6818) and host name ("localhost") are private to this script;
#   3. starts munged with a fresh key and its own socket, then slurmctld and slurmd with a slurm.conf
#      written to WORKDIR: one node "localhost" with this machine's cores, Slurm's default
#      MpiDefault=none, and no cgroups (ProctrackType=proctrack/linuxproc, TaskPlugin=task/none);
#   4. runs, in WORKDIR/runs, each with 2 tasks:
#        a. plain `srun python -m pshell` (the N-singletons mistake: pshell must refuse it),
#        b. `sbatch jobs/slurm.sbatch` on the built-in default scene, with the script's own choice of
#           launcher (srun --mpi=pmi2 here) and with PSHELL_LAUNCHER=mpirun,
#        c. a three-job restart chain with jobs/slurm_chain.sh and jobs/chain/in.sheet_*,
#      and prints each job's state, exit code and the lines that show what happened;
#   5. stops the daemons it started.
#
# Needs the checkout's .venv (tools/setup.sh) or PSHELL_VENV.  Exits non-zero if a check fails.
set -euo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
work=${1:-/tmp/pshell-slurm}
say() { printf 'slurm_local: %s\n' "$*" >&2; }

if [ "$(id -u)" != 0 ]; then say "needs root (daemons, apt-get, network namespace)"; exit 2; fi

# --- 1. packages -------------------------------------------------------------------------------------------
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  say "installing slurm-wlm and munge"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
fi

# --- 2. a private network namespace (re-run this script inside it) -----------------------------------------
if [ -z "${PSHELL_SLURM_NETNS:-}" ]; then
  PSHELL_SLURM_NETNS=1 exec unshare --net -- "$0" "$@"
fi
ip link set lo up
# glibc's getaddrinfo(AI_ADDRCONFIG), which Slurm uses, finds no IPv4 address to return while only
# 127.0.0.1 is configured: give lo one global-scope address too (it stays the only interface).
ip addr add 10.254.0.1/32 dev lo

venv=${PSHELL_VENV:-$top/.venv}
[ -x "$venv/bin/python" ] || { say "no venv at $venv (run tools/setup.sh or set PSHELL_VENV)"; exit 2; }
export PSHELL_VENV=$venv
rm -rf "$work"
mkdir -p "$work"/{spool/ctld,spool/d,log,munge,runs}
chmod 755 "$work"

# --- 3. daemons --------------------------------------------------------------------------------------------
pids=()
stop() {
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do kill "${pids[i]}" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
trap stop EXIT

# munged wants its key private and its socket's directory open to all
mkdir -p "$work/munge-key"
dd if=/dev/urandom of="$work/munge-key/munge.key" bs=1024 count=1 status=none
chown -R munge:munge "$work/munge" "$work/munge-key"
chmod 700 "$work/munge-key"; chmod 400 "$work/munge-key/munge.key"; chmod 755 "$work/munge"
runuser -u munge -- munged --foreground --key-file="$work/munge-key/munge.key" --socket="$work/munge/munge.socket" \
  --pid-file="$work/munge/munged.pid" --log-file="$work/munge/munged.log" --seed-file="$work/munge/seed" \
  2>"$work/log/munged.out" &
pids+=($!)
for _ in $(seq 50); do [ -S "$work/munge/munge.socket" ] && break; sleep 0.1; done
[ -S "$work/munge/munge.socket" ] || { say "munged did not start:"; cat "$work/log/munged.out" >&2; exit 1; }

cores=$(env -u OMP_NUM_THREADS nproc)
cat > "$work/slurm.conf" <<EOF
ClusterName=pshell-local
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$work/munge/munge.socket
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
StateSaveLocation=$work/spool/ctld
SlurmdSpoolDir=$work/spool/d
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$cores State=UNKNOWN
PartitionName=local Nodes=localhost Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
EOF
export SLURM_CONF=$work/slurm.conf
slurmctld -D -i -f "$SLURM_CONF" >"$work/log/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -N localhost -f "$SLURM_CONF" >"$work/log/slurmd.out" 2>&1 &
pids+=($!)
for _ in $(seq 100); do
  state=$(sinfo -h -o %T 2>/dev/null || true)
  [ "$state" = idle ] && break
  sleep 0.2
done
if [ "${state:-}" != idle ]; then
  say "the node did not come up (state '${state:-}'); logs in $work/log:"
  tail -n 20 "$work"/log/* >&2
  exit 1
fi
say "Slurm $(sinfo -V | awk '{print $2}') up: $(sinfo -h -o '%P %D node %c cpus %T'), MpiDefault=$(scontrol show config | sed -n 's/^MpiDefault *= *//p')"

# --- 4. the runs -------------------------------------------------------------------------------------------
failed=0
check() { if eval "$2"; then say "ok: $1"; else say "FAILED: $1"; failed=1; fi; }
show_job() {   # job id -> state and exit code, from scontrol (no accounting database here)
  scontrol show job "$1" 2>/dev/null | grep -oE 'JobState=[A-Z_]+|ExitCode=[0-9:]+' | tr '\n' ' '
}
wait_jobs() {
  for _ in $(seq 1800); do
    [ -z "$(squeue -h -o %i 2>/dev/null)" ] && return 0
    sleep 1
  done
  say "jobs still queued after 30 minutes"; return 1
}
export NUMBA_CACHE_DIR=${NUMBA_CACHE_DIR:-$work/numba}
"$venv/bin/python" -c "import pshell.kernels; pshell.kernels.load_all()"
export OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1

say "a. plain srun -n 2 (no MPI plugin: two unconnected copies)"
mkdir -p "$work/runs/a" && cd "$work/runs/a"
rc=0
srun -n 2 "$venv/bin/python" -m pshell > out 2> err || rc=$?
sed 's/^/    /' err >&2
check "plain srun refused (exit $rc, $(grep -c '^ERROR' err) ERROR line for 2 tasks, no log.pshell)" \
  '[ $rc -ne 0 ] && [ "$(grep -c "^ERROR" err)" = 1 ] && grep -q "srun --mpi=pmi2" err && [ ! -e log.pshell ]'

# one 2-rank job prints "Created N atoms" once and "on 2 procs" in every Loop line; N copies would not
one_job() { [ "$(grep -c '^Created .* atoms' "$1")" = 1 ] && ! grep -q 'on 1 procs' "$1" &&
            grep -q 'on 2 procs' "$1" && grep -q 'exited with status 0' "$1"; }
for launcher in auto mpirun; do
  say "b. PSHELL_LAUNCHER=$launcher sbatch --ntasks=2 jobs/slurm.sbatch (default scene)"
  mkdir -p "$work/runs/b-$launcher" && cd "$work/runs/b-$launcher"
  args=()   # the full default scene once; with mpirun a smaller block (the same checks, a shorter wait)
  [ "$launcher" = mpirun ] && args=(-var nx 20 -var ny 8 -var nz 8 -var npull 600)
  jid=$(PSHELL_LAUNCHER=$launcher sbatch --parsable --ntasks=2 "$top/jobs/slurm.sbatch" ${args[@]+"${args[@]}"})
  wait_jobs
  say "job $jid: $(show_job "$jid")"
  grep -E '^pshell job: command|^Created .* atoms|^Loop time|exited with' "pshell-$jid.out" | sed 's/^/    /' >&2
  check "default scene ($launcher): one 2-rank job, exit 0" 'one_job "pshell-$jid.out"'
done

say "c. three-job restart chain (jobs/slurm_chain.sh 3 ... --ntasks=2)"
mkdir -p "$work/runs/c" && cd "$work/runs/c"
mapfile -t jids < <("$top/jobs/slurm_chain.sh" 3 "$top/jobs/chain/in.sheet_start" "$top/jobs/chain/in.sheet_continue" --ntasks=2)
say "submitted ${jids[*]}"
wait_jobs
for j in "${jids[@]}"; do say "job $j: $(show_job "$j")"; done
for s in 1 2 3; do
  say "segment $s:"; grep -E '^Reading restart|^Wrote restart|^Loop time' "log.seg$s" | sed 's/^/    /' >&2
done
summary=$("$venv/bin/python" - <<'PY'
import re
import h5py
import numpy as np
rows = h5py.File("broken_bonds.h5", "r")["broken_bonds"][:]
bonds = []
for s in (1, 2, 3):
    table = open(f"log.seg{s}").read().split("Step")[1].split("Loop time")[0].split("\n")
    values = [line.split() for line in table[1:] if line.strip()]
    bonds.append((int(values[0][2]), int(values[-1][2])))
pairs = np.unique(rows[["id1", "id2"]])
print(len(rows), len(pairs), bonds[0][0] - bonds[-1][1], rows["time"].min(), rows["time"].max(),
      " ".join(f"{a}->{b}" for a, b in bonds))
PY
)
read -r nrec nuniq nlost tmin tmax rest <<<"$summary"
say "broken_bonds.h5: $nrec records, $nuniq distinct bonds, steps $tmin..$tmax; thermo bonds per segment $rest"
check "chain: 3 jobs COMPLETED, one record per bond lost ($nlost), none twice" \
  '[ "$nrec" = "$nlost" ] && [ "$nuniq" = "$nrec" ] && [ "$(for j in "${jids[@]}"; do show_job "$j"; done | grep -o COMPLETED | wc -l)" = 3 ]'

cd "$work"
if [ $failed -ne 0 ]; then say "some checks failed; logs in $work/log and $work/runs"; exit 1; fi
say "all checks passed; outputs in $work/runs"
