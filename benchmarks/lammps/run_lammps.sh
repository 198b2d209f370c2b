#!/usr/bin/env bash
# Time LAMMPS (GRANULAR package: gran/hooke/history, fix wall/gran, fix nve/sphere, bin
# neighbour list, skin 0.1) on a state file, in the issue-5 output format of bench_chute_step.
#   benchmarks/lammps/run_lammps.sh [--state FILE] [--steps N] [--ranks R] [--dt DT] [--skin S]
# Needs `lmp` (Debian package lammps) and, for R > 1, `mpirun` (pulled in by that package).
# Prints the observables of bench_chute_step --report ("report after"), then the
# "particle-steps/s: <number>" line.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
state="$here/../../../shared/bench/chute35_mono_state.txt"
steps=2000 ranks=1 dt=2e-5 skin=0.1
while [ $# -gt 0 ]; do
  case "$1" in
    --state) state=$2; shift 2 ;;
    --steps) steps=$2; shift 2 ;;
    --ranks) ranks=$2; shift 2 ;;
    --dt) dt=$2; shift 2 ;;
    --skin) skin=$2; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
command -v lmp >/dev/null || { echo "lmp not found: apt-get install lammps" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 "$here/state_to_lammps.py" "$state" "$work" --steps "$steps" --dt "$dt" --skin "$skin"
cd "$work"
if [ "$ranks" -gt 1 ]; then
  OMP_NUM_THREADS=1 mpirun --allow-run-as-root --oversubscribe -np "$ranks" lmp -in in.chute -log log.lammps >out.txt 2>&1
else
  OMP_NUM_THREADS=1 lmp -in in.chute -log log.lammps >out.txt 2>&1
fi
grep -q "^Loop time" log.lammps || { cat out.txt >&2; exit 1; }
lmp_version=$(head -1 log.lammps)
natoms=$(awk '/^Loop time/ {print $(NF-1)}' log.lammps)
awk -v steps="$steps" '$1 == steps && NF == 5 {printf "report after (step %d): E_translational %s  E_rotational %s  mean_vx %s  com_z %s\n", $1, $2, $3, $4, $5}' log.lammps
grep -E "^Loop time|^Neighbor list builds|^(Pair|Neigh|Comm|Modify|Other) " log.lammps
awk -v n="$natoms" -v v="$lmp_version" -v r="$ranks" '/^Loop time/ {t = $4; s = $9}
  END {printf "%s, %s MPI rank(s)\ntime per step: %.3f us\nparticle-steps/s: %.4g\n", v, r, 1e6 * t / s, n * s / t}' log.lammps
