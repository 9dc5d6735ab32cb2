#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, a campaign submitted to it as a 3-task job array
# (campaigns/slurm.sh), merged, and compared byte for byte with the same campaign run unsharded.
#
#   tools/slurm_campaign_test.sh target/release/deckland
#
# Installs slurm-wlm and munge from Debian's packages if they are missing (needs root, as CI
# has). The cluster's configuration, state and logs live in a temporary directory; the daemons
# are stopped at the end whatever happens.
set -euo pipefail
deckland=$(realpath "${1:?usage: tools/slurm_campaign_test.sh DECKLAND_BINARY}")
repo=$(cd "$(dirname "$0")/.." && pwd)

if ! command -v slurmctld > /dev/null || ! command -v munged > /dev/null; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge > /dev/null
fi

work=$(mktemp -d /tmp/deckland-slurm.XXXXXX)
pids=()
cleanup() {
    for pid in "${pids[@]}"; do kill "$pid" 2> /dev/null || true; done
    wait 2> /dev/null || true
}
trap cleanup EXIT

# munge: the key the package made, or one of our own.
key=/etc/munge/munge.key
if [ ! -s "$key" ]; then
    mkdir -p /etc/munge
    dd if=/dev/urandom bs=1 count=1024 of="$key" status=none
    chmod 400 "$key"
fi
mkdir -p "$work/munge"
chmod 700 "$work/munge"
munged --force --key-file="$key" --socket="$work/munge/munge.socket" \
    --pid-file="$work/munge/munged.pid" --log-file="$work/munge/munged.log" \
    --seed-file="$work/munge/munged.seed"
pids+=("$(cat "$work/munge/munged.pid")")

host=$(hostname -s)
cpus=$(nproc)
mkdir -p "$work/state" "$work/spool" "$work/log"
cat > "$work/slurm.conf" << EOF
ClusterName=deckland
SlurmctldHost=$host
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
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
SlurmctldPort=16817
SlurmdPort=16818
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=main Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$work/slurm.conf"
slurmctld -f "$SLURM_CONF" -i
slurmd -f "$SLURM_CONF"
for _ in $(seq 1 60); do
    [ -f "$work/slurmctld.pid" ] && [ -f "$work/slurmd.pid" ] && break
    sleep 0.5
done
pids+=("$(cat "$work/slurmctld.pid")" "$(cat "$work/slurmd.pid")")
for _ in $(seq 1 60); do
    state=$(sinfo -h -N -o '%t' 2> /dev/null | head -1 || true)
    [ "$state" = "idle" ] && break
    sleep 1
done
if [ "$state" != "idle" ]; then
    echo "slurm: the node did not come up (state '$state')" >&2
    cat "$work/log/"*.log >&2
    exit 1
fi

# A small campaign: the paper's deck with ideal actuators, 12 runs.
cat > "$work/campaign.toml" << 'EOF'
name = "slurm-check"
description = "three shards through Slurm against the unsharded campaign"
scenario = "paper-oscillating"
runs = 12
seed = 3

[set]
"vehicle.actuators" = "ideal"

[inputs]
"initial.north_m" = "uniform(-2, 2)"
"initial.height_m" = "uniform(3, 5)"
"controller.k3_mps" = "choice([4.0, 6.0])"
EOF
cd "$work"
DECKLAND="$deckland" sbatch --wait --array=1-3 --chdir="$work" \
    "$repo/campaigns/slurm.sh" "$work/campaign.toml" "$work/shards" > "$work/sbatch.out"
cat "$work/sbatch.out"
"$deckland" campaign merge "$work"/shards/shard-* --out "$work/merged" 2> "$work/merge.err"
"$deckland" campaign "$work/campaign.toml" --out "$work/whole" 2> "$work/whole.err"
for file in runs.csv stats.json report.html; do
    if ! cmp "$work/merged/$file" "$work/whole/$file"; then
        echo "slurm: the merged $file differs from the unsharded campaign's" >&2
        exit 1
    fi
done
shards=$(ls -d "$work"/shards/shard-* | wc -l)
echo "slurm: 3-task array ran $shards shards; merged runs.csv, stats.json and report.html equal the unsharded campaign's"
rm -rf "$work"
