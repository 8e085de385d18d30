#!/usr/bin/env bash
# Submit a restart chain to SLURM: SEGMENTS jobs of jobs/slurm.sbatch, each starting only after the
# previous one ended with exit status 0 (--dependency=afterok), so a failed segment never lets the next
# one read a missing or stale restart file (docs/jobs.md, "Continuing a run in a chained job").
#
#   jobs/slurm_chain.sh SEGMENTS START_DECK CONTINUE_DECK [sbatch options ...]
#   jobs/slurm_chain.sh 3 jobs/chain/in.sheet_start jobs/chain/in.sheet_continue --ntasks=2
#
# The first job runs START_DECK (which ends with write_restart), the others CONTINUE_DECK (which starts
# with read_restart and ends with write_restart); each gets -var seg K and its own log, log.seg<K>.
# sbatch options (--ntasks, --time, ...) go to every job.  Prints the job ids, one per line.  A job
# whose predecessor failed is cancelled (--kill-on-invalid-dep=yes) instead of pending forever.
set -euo pipefail
if [ $# -lt 3 ] || ! [ "$1" -ge 1 ] 2>/dev/null; then
  echo "usage: jobs/slurm_chain.sh SEGMENTS START_DECK CONTINUE_DECK [sbatch options ...]" >&2; exit 2
fi
segments=$1 start=$2 continue=$3
shift 3
script="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/slurm.sbatch"
for deck in "$start" "$continue"; do
  [ -f "$deck" ] || { echo "pshell chain: deck '$deck' not found (relative to $PWD)" >&2; exit 2; }
done
jid=$(sbatch --parsable "$@" "$script" "$start" -var seg 1 -log log.seg1); jid=${jid%%;*}
echo "$jid"
for ((seg = 2; seg <= segments; seg++)); do
  jid=$(sbatch --parsable --dependency=afterok:"$jid" --kill-on-invalid-dep=yes "$@" "$script" "$continue" \
        -var seg "$seg" -log "log.seg$seg"); jid=${jid%%;*}
  echo "$jid"
done
