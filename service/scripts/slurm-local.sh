#!/usr/bin/env bash
# A one-host Slurm (munged, slurmctld, slurmd) for the tests and for trying the slurm launcher.
#
#   slurm-local.sh up DIR     write DIR/slurm.conf for this host, start the three daemons,
#                             wait until the node is idle; prints SLURM_CONF=DIR/slurm.conf
#   slurm-local.sh down DIR   stop the daemons started in DIR
#
# Everything (config, munge key and socket, state, spool, logs, pid files) lives under DIR,
# the ports are chosen free, and nothing in /etc is touched, so it may run beside another one.
# Clients find it through SLURM_CONF. Needs Debian's slurm-wlm and munge (`make deps`).
# As root the daemons run as root (SlurmUser=root); processes are tracked by
# proctrack/linuxproc with task/none, which need no cgroups.
set -euo pipefail

cmd=${1:-}
dir=${2:-}
[[ -n "$cmd" && -n "$dir" ]] || { echo "usage: $0 up|down DIR" >&2; exit 2; }

stop_pid() {
  local file=$1
  [[ -s "$file" ]] || return 0
  local pid
  pid=$(cat "$file")
  if kill -0 "$pid" 2>/dev/null; then
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
  fi
  rm -f "$file"
}

if [[ "$cmd" == down ]]; then
  stop_pid "$dir/slurmd.pid"
  stop_pid "$dir/slurmctld.pid"
  stop_pid "$dir/munged.pid"
  exit 0
fi
[[ "$cmd" == up ]] || { echo "usage: $0 up|down DIR" >&2; exit 2; }

for bin in munged slurmctld slurmd sbatch; do
  command -v "$bin" >/dev/null || [[ -x "/usr/sbin/$bin" ]] || {
    echo "$0: $bin not found: install slurm-wlm and munge (make deps)" >&2; exit 3; }
done
export PATH="$PATH:/usr/sbin"

mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
chmod 700 "$dir"
mkdir -p "$dir/state" "$dir/spool" "$dir/log" "$dir/munge"
chmod 700 "$dir/munge"

free_port() {
  python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

host=$(hostname -s)
cpus=$(nproc)
user=$(id -un)
mem=$(awk '/MemTotal/ {print int($2 / 1024 * 0.8)}' /proc/meminfo)

# munge: our own key and socket.
key="$dir/munge/munge.key"
[[ -s "$key" ]] || { dd if=/dev/urandom of="$key" bs=1024 count=1 status=none; chmod 400 "$key"; }
socket="$dir/munge/munge.socket"
munged --force --socket="$socket" --key-file="$key" --pid-file="$dir/munged.pid" \
  --log-file="$dir/log/munged.log" --seed-file="$dir/munge/munged.seed"

cat > "$dir/slurm.conf" <<EOF
# Written by service/scripts/slurm-local.sh for one host ($host).
ClusterName=lbdemtest
# Loopback addresses: nothing depends on how (or whether) this host's name resolves.
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$(free_port)
SlurmdPort=$(free_port)
SlurmUser=$user
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$socket
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
# Slurm's default 30 s between SIGTERM and SIGKILL (a loaded host may need more than a few
# seconds to write the checkpoint; srun gives up after KillWait + 2 s and exits 143); ended jobs stay
# visible to squeue for a while, no accounting database (sacct reads nothing here).
KillWait=30
MinJobAge=600
InactiveLimit=0
SlurmctldTimeout=30
SlurmdTimeout=30
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
EOF

export SLURM_CONF="$dir/slurm.conf"
slurmctld -i -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF"

for _ in $(seq 150); do
  state=$(sinfo -h -N -o '%t' 2>/dev/null | head -n1 || true)
  [[ "$state" == idle ]] && { echo "SLURM_CONF=$SLURM_CONF"; exit 0; }
  sleep 0.2
done
echo "$0: the node did not become idle (state: ${state:-none}); logs in $dir/log" >&2
tail -n 20 "$dir/log/slurmctld.log" "$dir/log/slurmd.log" >&2 || true
exit 1
