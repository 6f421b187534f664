#!/usr/bin/env bash
# Start a one-node SLURM test cluster (munged, slurmctld, slurmd) whose config, state, logs and
# pidfiles all live in one folder: $EVOGEN_SLURM_DIR (default /tmp/evogen-slurm). As root, after
# install.sh. Idempotent: what already runs is left alone. Waits until the node takes jobs.
# Clients then need:  export SLURM_CONF=$EVOGEN_SLURM_DIR/etc/slurm.conf
#
# EVOGEN_SLURM_CPUS  CPUs the node advertises (default: 2 x nproc, so two 2-rank jobs share a
#                    2-core machine; SlurmdParameters=config_overrides lets slurmd accept it).
# EVOGEN_SLURM_PORT  slurmctld port; slurmd uses the next one (default 6817).
set -euo pipefail
export PATH=$PATH:/usr/sbin:/sbin

dir=${EVOGEN_SLURM_DIR:-/tmp/evogen-slurm}
cpus=${EVOGEN_SLURM_CPUS:-$(($(nproc) * 2))}
port=${EVOGEN_SLURM_PORT:-6817}
conf=$dir/etc/slurm.conf
node=$(hostname -s)

alive() { [ -s "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }
die() {  # a message, the daemons' last log lines, exit 1
  echo "up.sh: $*" >&2
  for f in "$dir"/log/*.log "$dir"/munge/munged.log; do
    [ ! -f "$f" ] || { echo "--- $f" >&2; tail -n 20 "$f" >&2; }
  done
  exit 1
}

for cmd in munged slurmctld slurmd sinfo; do
  command -v "$cmd" >/dev/null || die "$cmd not found; run slurm/testbed/install.sh first"
done
mkdir -p "$dir"/{etc,log,run,spool/ctld,spool/d,munge}

# munged: own socket, pidfile and log in $dir/munge, as user munge, with the system key.
chown munge:munge "$dir/munge"
chmod 755 "$dir/munge"
key=/etc/munge/munge.key
if [ ! -s "$key" ]; then
  install -d -o munge -g munge -m 700 /etc/munge
  dd if=/dev/urandom of="$key" bs=1 count=1024 status=none
fi
chown munge:munge "$key"
chmod 600 "$key"

# The node line copies `slurmd -C`, with fewer MB (or the node drains) and $cpus CPUs.
real_mb=$(slurmd -C | sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p')
cat > "$conf.new" <<CONF
# Written by slurm/testbed/up.sh: a one-node test cluster for evogen-dist.
ClusterName=evogen-test
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge/munge.socket,cred_expire=5
StateSaveLocation=$dir/spool/ctld
SlurmdSpoolDir=$dir/spool/d
SlurmctldPidFile=$dir/run/slurmctld.pid
SlurmdPidFile=$dir/run/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=pmi2
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0,bf_interval=1,sched_interval=2
EnforcePartLimits=ALL
SlurmdParameters=config_overrides
ReturnToService=2
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/filetxt
JobCompLoc=$dir/log/jobcomp.txt
KillWait=10
MinJobAge=600
InactiveLimit=0
MailProg=/bin/true
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$((real_mb * 9 / 10)) State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
# A changed config restarts the cluster (down.sh); an unchanged one leaves what runs alone.
if cmp -s "$conf.new" "$conf"; then
  rm "$conf.new"
else
  [ ! -f "$conf" ] || bash "$(dirname "$0")/down.sh"
  mv "$conf.new" "$conf"
fi

export SLURM_CONF=$conf
if ! alive "$dir/munge/munged.pid"; then
  runuser -u munge -- munged --socket="$dir/munge/munge.socket" --key-file="$key" \
    --pid-file="$dir/munge/munged.pid" --log-file="$dir/munge/munged.log" \
    --seed-file="$dir/munge/munged.seed" --force
fi
# A fresh slurmctld forgets earlier jobs (-c): those of a killed session would come back.
alive "$dir/run/slurmctld.pid" || slurmctld -c -f "$conf"
alive "$dir/run/slurmd.pid" || slurmd -f "$conf"

deadline=$((SECONDS + 30))
until [[ "$(sinfo -h -n "$node" -o %T 2>/dev/null)" =~ ^(idle|mixed|allocated|completing)$ ]]; do
  [ $SECONDS -lt $deadline ] || die "node $node not up after 30 s: $(sinfo -h -N -o '%N %T %E')"
  sleep 0.5
done
echo "SLURM test cluster up: export SLURM_CONF=$conf"
