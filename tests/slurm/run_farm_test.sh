#!/bin/bash
# sprune farm against a real single-node Slurm started here: munged,
# slurmctld and slurmd (Debian's munge and slurm-wlm) on localhost, with a
# generated slurm.conf in a temporary folder, stopped again however the test
# ends. A tiny landscape's 2 frames in 4 tiles each are farmed and assembled,
# and each frame must be byte-identical to the one-process render; then one
# task is made to fail once (a wrapper program in place of sprune), and must
# be resubmitted once, reported, and the frames still identical; one that
# always fails must end the farm with an error naming it; and whole frames
# (no tiles) are farmed without an assembly.
#
# usage: run_farm_test.sh SPRUNE   (exit 77, ctest's skip, where Slurm cannot run here)
set -uo pipefail
sprune=${1:?usage: run_farm_test.sh SPRUNE}
sprune=$(readlink -f "$sprune")

skip() { echo "SKIP: $*"; exit 77; }
[ "$(id -u)" = 0 ] || skip "a private Slurm needs root (SlurmUser=root, slurmd runs jobs as their user)"
for p in munged slurmctld slurmd; do
    [ -x /usr/sbin/$p ] || command -v $p >/dev/null || skip "$p not installed (Debian: munge, slurm-wlm)"
done
for p in sbatch scontrol scancel sinfo; do command -v $p >/dev/null || skip "$p not installed (Debian: slurm-client)"; done
[ -r /etc/munge/munge.key ] || skip "no munge key (/etc/munge/munge.key)"
command -v python3 >/dev/null || skip "python3 is needed to pick free ports"

work=$(mktemp -d /tmp/sprune-slurm.XXXXXX)
pids=()
cleanup() {
    # Only the daemons this test started, by their pids.
    for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null; done
    for pid in "${pids[@]}"; do
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        kill -9 "$pid" 2>/dev/null
    done
    [ -n "${KEEP:-}" ] && echo "kept $work" || rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*"; for f in "$work"/*.log; do echo "--- $f"; tail -n 20 "$f"; done; exit 1; }

read -r ctld_port slurmd_port < <(python3 -c '
import socket
s = [socket.socket() for _ in range(2)]
for x in s: x.bind(("127.0.0.1", 0))
print(*[x.getsockname()[1] for x in s])')
cpus=$(nproc)
mem=$(slurmd -C | sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p')
mkdir -p "$work/state" "$work/spool"
conf=$work/slurm.conf
cat > "$conf" <<CONF
ClusterName=sprunetest
SlurmctldHost=localhost
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$work/munge.socket
CredType=cred/munge
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobCompType=jobcomp/filetxt
JobCompLoc=$work/jobcomp.log
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=1
MinJobAge=600
# Arrays of at most 5 tasks: the 8 tasks of 2 frames x 4 tiles take two.
MaxArraySize=5
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=${mem:-1000} State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$conf

munged --force --socket="$work/munge.socket" --pid-file="$work/munged.pid" --log-file="$work/munged.log" \
    --seed-file="$work/munge.seed" --key-file=/etc/munge/munge.key || fail "munged did not start"
for _ in $(seq 50); do [ -s "$work/munged.pid" ] && break; sleep 0.1; done
pids+=("$(cat "$work/munged.pid")")
slurmctld -D -f "$conf" >"$work/slurmctld.out.log" 2>&1 &
pids+=($!)
slurmd -D -N localhost -f "$conf" >"$work/slurmd.out.log" 2>&1 &
pids+=($!)
for _ in $(seq 150); do
    state=$(sinfo -h -n localhost -o %T 2>/dev/null)
    [ "$state" = idle ] && break
    sleep 0.2
done
[ "$state" = idle ] || fail "the node did not come up idle (state '$state')"
echo "slurm up: ctld port $ctld_port, slurmd port $slurmd_port"

cd "$work" || exit 1
mkdir -p scene ref
"$sprune" generate landscape --leaves 30000 --leaves-per-shape 500 --species 2 --variation 1 --width 64 --height 48 \
    --spp 2 -o scene/landscape.json >/dev/null || fail "generate landscape"
json=$work/scene/landscape.json
"$sprune" render "$json" --frames 1-2 --quiet -o "$work/ref/frame.%04d.png" >/dev/null || fail "the local render"

check_frames() {
    for f in 1 2; do
        name=$(printf 'frame.%04d.png' $f)
        cmp -s "$work/ref/$name" "$1/$name" || fail "$1/$name differs from the one-process render"
    done
}

start=$(date +%s)
"$sprune" farm "$json" --frames 1-2 --tiles 4 -o "$work/farm" --poll 0.5 | tee "$work/farm.out" ||
    fail "sprune farm failed"
check_frames "$work/farm"
grep -q "submitted 8 render tasks as job arrays" "$work/farm.out" || fail "farm did not submit 8 tasks in two arrays"
echo "ok: 2 frames x 4 tiles farmed and assembled, byte-identical ($(( $(date +%s) - start )) s)"

# A task that fails once: the wrapper fails frame 2's tile 3 (task 6) the first time.
cat > "$work/flaky-sprune" <<WRAP
#!/bin/bash
case "\$*" in *"--frames 2 --tile 3/4 "*) task6=yes ;; *) task6=no ;; esac
if [ "\$task6" = yes ] && [ ! -e "$work/failed-once" ]; then
    touch "$work/failed-once"; echo "failing on purpose" >&2; exit 3
fi
exec "$sprune" "\$@"
WRAP
chmod +x "$work/flaky-sprune"
"$sprune" farm "$json" --frames 1-2 --tiles 4 -o "$work/farm2" --poll 0.5 --sprune "$work/flaky-sprune" |
    tee "$work/farm2.out" || fail "sprune farm with one flaky task failed"
grep -q "task 6 (frame 2, tile 3/4) of job [0-9]*: FAILED" "$work/farm2.out" || fail "the failure was not reported"
grep -q "resubmitted 1 failed task (6)" "$work/farm2.out" || fail "the failed task was not resubmitted"
[ "$(grep -c resubmitted "$work/farm2.out")" = 1 ] || fail "resubmitted more than once"
check_frames "$work/farm2"
echo "ok: a failed task was resubmitted once and the frames are byte-identical"

# A task that always fails: farm ends non-zero after one resubmission, naming it.
cat > "$work/broken-sprune" <<WRAP
#!/bin/bash
case "\$*" in *"--frames 1 --tile 2/4 "*) exit 4 ;; esac
exec "$sprune" "\$@"
WRAP
chmod +x "$work/broken-sprune"
if "$sprune" farm "$json" --frames 1-1 --tiles 4 -o "$work/farm3" --poll 0.5 --sprune "$work/broken-sprune" \
    >"$work/farm3.out" 2>&1; then
    fail "farm succeeded with a task that always fails"
fi
grep -q "task 1 (frame 1, tile 2/4) failed 2 times" "$work/farm3.out" || { cat "$work/farm3.out"; fail "the final failure was not reported"; }
echo "ok: a task failing twice ends the farm with its name ($(( $(date +%s) - start )) s in all)"


# Whole frames: a task a frame, no tiles and no assembly.
"$sprune" farm "$json" --frames 1-2 -o "$work/farm4" --poll 0.5 >"$work/farm4.out" 2>&1 ||
    { cat "$work/farm4.out"; fail "sprune farm of whole frames failed"; }
grep -q "submitted 2 render tasks" "$work/farm4.out" || fail "farm did not submit a task a frame"
grep -q "assembly" "$work/farm4.out" && fail "an assembly was submitted for whole frames"
check_frames "$work/farm4"
echo "ok: whole frames farmed, byte-identical ($(( $(date +%s) - start )) s in all)"
