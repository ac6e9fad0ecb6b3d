#!/usr/bin/env bash
# A real Slurm run of `dynray render` as a job array (issue 16): installs Debian's slurm-wlm and
# munge when missing, starts munged, slurmctld and slurmd as a one-node cluster on localhost
# (config under a temporary folder, ports chosen at random), submits `sbatch --array=1-4`
# rendering 12 frames, and checks that every frame exists exactly once and is byte-identical to
# an unsharded render. The daemons it started are stopped by PID, also on failure.
# Run from the crate root as root: bash .ci/slurm-test.sh
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
fi
cargo build --release --bin dynray -q
bin="$root/target/release/dynray"

tmp=$(mktemp -d /tmp/dynray-slurm.XXXXXX)
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$p" 2>/dev/null || true
  done
  rm -rf "$tmp"
}
trap cleanup EXIT

host=$(hostname -s)
cpus=$(nproc)
port=$(( 20000 + RANDOM % 20000 ))
mkdir -p "$tmp"/{munge,state,spool,out,ref,log}
chmod 700 "$tmp/munge"

# munged with a key and socket of its own.
dd if=/dev/urandom of="$tmp/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$tmp/munge/munge.key"
munged --force --key-file="$tmp/munge/munge.key" --socket="$tmp/munge/munge.sock" \
  --pid-file="$tmp/munge/munged.pid" --log-file="$tmp/log/munged.log" \
  --seed-file="$tmp/munge/munge.seed" --foreground >"$tmp/log/munged.out" 2>&1 &
pids+=($!)
for _ in $(seq 50); do [ -S "$tmp/munge/munge.sock" ] && break; sleep 0.1; done

conf="$tmp/slurm.conf"
cat > "$conf" <<CONF
ClusterName=dynrayci
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$(( port + 1 ))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$tmp/munge/munge.sock
CredType=cred/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SwitchType=switch/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/log/slurmctld.log
SlurmdLogFile=$tmp/log/slurmd.log
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=ci Nodes=$host Default=YES MaxTime=INFINITE State=UP OverSubscribe=YES
CONF
export SLURM_CONF="$conf"

slurmctld -D -i -f "$conf" >"$tmp/log/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -f "$conf" -N "$host" >"$tmp/log/slurmd.out" 2>&1 &
pids+=($!)

fail() {
  echo "slurm-test: FAILED: $*" >&2
  for f in "$tmp"/log/* "$tmp"/out/*.log; do
    [ -f "$f" ] && { echo "--- $f" >&2; tail -n 20 "$f" >&2; }
  done
  exit 1
}

up=0
for _ in $(seq 100); do
  if sinfo -h -o '%T' 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then up=1; break; fi
  sleep 0.2
done
[ "$up" = 1 ] || fail "the node did not come up"

frames=12
args=(render twister --triangles 2000 --frames "0..$frames" --size 48x32 --aov all --threads 1)
job=$(sbatch --parsable --array=1-4 --cpus-per-task=1 --output="$tmp/out/task_%a.log" \
  --wrap="'$bin' ${args[*]} --out '$tmp/out/f_####.exr'") || fail "sbatch refused the job"
job=${job%%;*}
done_=0
for _ in $(seq 600); do
  if [ -z "$(squeue -h -j "$job" 2>/dev/null)" ]; then done_=1; break; fi
  sleep 0.2
done
[ "$done_" = 1 ] || fail "job $job did not finish within 120 s"

"$bin" "${args[@]}" --out "$tmp/ref/f_####.exr" 2>/dev/null
for a in 1 2 3 4; do
  grep -q "frame(s) written" "$tmp/out/task_$a.log" || fail "task $a did not render"
done
n=0
for f in $(seq 0 $(( frames - 1 ))); do
  name=$(printf 'f_%04d.exr' "$f")
  [ -f "$tmp/out/$name" ] || fail "frame $f is missing"
  cmp -s "$tmp/out/$name" "$tmp/ref/$name" || fail "frame $f differs from the unsharded render"
  n=$(( n + 1 ))
done
count=$(find "$tmp/out" -name '*.exr' | wc -l)
others=$(find "$tmp/out" -name '.*' | wc -l)
[ "$count" = "$frames" ] || fail "$count EXR files, expected $frames"
[ "$others" = 0 ] || fail "$others temporary files left"
written=$(cat "$tmp"/out/task_*.log | grep -o '^dynray: [0-9]* frame' | awk '{s += $2} END {print s}')
[ "$written" = "$frames" ] || fail "the tasks wrote $written frames in all, expected $frames (each once)"
echo "slurm-test: 1 passed, 0 failed (job $job: 4 array tasks wrote $n frames, each once, byte-identical to the unsharded render)"
