#!/usr/bin/env bash
# tests/vcan/guest.sh ENV-FILE — the part of tests/vcan/run that runs next to vcan0: inside the
# VM (chrooted into the host root), or directly on a host whose kernel has vcan.
#
# Creates vcan0 and vcan1 (CAN FD, mtu 72) unless they exist, runs the can-utils checks and
# then the integration-test binary, writes into $VCAN_RESULTS: tests.log, timing, summary
# (`vcan: N passed, M failed`) and rc (0 all passed, 1 something failed).
# Every wait has a timeout: a read that waits on a frame that never comes would hang the VM.
set -u
# shellcheck disable=SC1090
. "$1"
cd "$VCAN_REPO" || exit 2
results=$VCAN_RESULTS
uptime_s() { cut -d' ' -f1 /proc/uptime; }
t_guest0=$(uptime_s)
echo "boot: guest reached the test script at ${t_guest0} s of guest uptime" >"$results/timing"
echo "vcan-guest: $(uname -sr), $(nproc) CPU(s); test script started at ${t_guest0} s uptime"

passed=0
failed=0
check() { # check NAME CMD...: run one can-utils check, count it
    local name=$1; shift
    if "$@"; then
        echo "check $name ... ok"; passed=$((passed + 1))
    else
        echo "check $name ... FAILED"; failed=$((failed + 1))
    fi
}

created=()
for ifc in vcan0 vcan1; do
    if ! ip link show "$ifc" >/dev/null 2>&1; then
        ip link add dev "$ifc" type vcan && created+=("$ifc")
    fi
    # CAN FD needs mtu 72; setting it needs the link down.
    ip link set "$ifc" down 2>/dev/null
    ip link set "$ifc" mtu 72 2>/dev/null
    ip link set "$ifc" up 2>/dev/null
done
cleanup_links() { for ifc in "${created[@]+"${created[@]}"}"; do ip link delete "$ifc" 2>/dev/null; done; }
trap cleanup_links EXIT
ip -details link show vcan0 2>&1 | head -n 3

tmp=$(mktemp -d)

# candump in the background, started for sure: exec over 9p is slow under TCG, so a frame sent
# right after spawning candump can come before its socket is bound. Probe frames (ID 7FF) are
# sent until one shows in the output; the caller then sends, and stop_candump ends it.
start_candump() { # start_candump FILE IFACE: sets cd_pid
    timeout 30 candump -L "$2" >"$1" &
    cd_pid=$!
    local i
    for i in $(seq 1 40); do
        cansend "$2" 7FF#00
        sleep 0.25
        grep -q " $2 7FF#00\$" "$1" && return 0
        kill -0 $cd_pid 2>/dev/null || return 1
    done
    return 1
}
stop_candump() { # stop_candump FILE: ends candump, drops the probe frames from FILE
    sleep 0.5
    kill -INT $cd_pid 2>/dev/null
    wait $cd_pid 2>/dev/null
    grep -v ' 7FF#00$' "$1" >"$1.clean"
    mv "$1.clean" "$1"
}
# cansend → candump -L: a classic frame arrives, byte for byte.
chk_classic() {
    start_candump "$tmp/classic" vcan0 || return 1
    cansend vcan0 123#DEADBEEF
    stop_candump "$tmp/classic"
    grep -q ' vcan0 123#DEADBEEF$' "$tmp/classic" || { cat "$tmp/classic"; return 1; }
}
# A CAN FD frame (64 bytes, BRS) needs mtu 72 on the link and on both sockets.
chk_fd() {
    local data
    data=$(printf '%02X' $(seq 0 63))
    start_candump "$tmp/fd" vcan0 || return 1
    cansend vcan0 "201##1$data"
    stop_candump "$tmp/fd"
    # candump prints the FD flags nibble with CANFD_FDF (0x04) set on newer can-utils: 1 or 5.
    grep -Eq " vcan0 201##[15]$data\$" "$tmp/fd" || { cat "$tmp/fd"; return 1; }
}
# canplayer replays a candump -L log into vcan0 (the live-equals-replay tests rely on it).
chk_canplayer() {
    printf '(1.000000) vcan0 101#0102030405\n(1.001000) vcan0 102#0607080900\n(1.002000) vcan0 300##10011\n' >"$tmp/in.log"
    start_candump "$tmp/played" vcan0 || return 1
    timeout 10 canplayer -I "$tmp/in.log" || return 1
    stop_candump "$tmp/played"
    # compare interface, id and data; the FD flags nibble may carry CANFD_FDF (0x04)
    local norm='s/^[^ ]* //; s/##[0-9A-F]/##/'
    [ "$(sed "$norm" "$tmp/played")" = "$(sed "$norm" "$tmp/in.log")" ] || { cat "$tmp/played"; return 1; }
}
# A read with nothing to receive must end by its timeout (never hang).
chk_timeout() {
    timeout 1 candump -L vcan1 >/dev/null
    [ $? = 124 ]
}
check cansend-candump-classic chk_classic
check cansend-candump-fd64 chk_fd
check canplayer-replay chk_canplayer
check candump-timeout chk_timeout

# The Rust integration tests (one at a time: they share vcan0).
t_tests0=$(uptime_s)
echo "vcan-guest: running $VCAN_TEST_BIN (timeout ${VCAN_TEST_TIMEOUT} s)"
timeout -k 5 "$VCAN_TEST_TIMEOUT" "$VCAN_TEST_BIN" --test-threads=1 "${VCAN_TEST_ARGS[@]+"${VCAN_TEST_ARGS[@]}"}" \
    >"$results/tests.log" 2>&1 &
tp=$!
tail -n +1 --pid=$tp -f "$results/tests.log" 2>/dev/null
wait $tp
trc=$?
t_tests1=$(uptime_s)
if [ -n "${VCAN_TRACE:-}" ]; then PS4='+ $(cut -d" " -f1 /proc/uptime) '; set -x; fi
[ $trc = 124 ] && echo "vcan-guest: the test binary TIMED OUT after ${VCAN_TEST_TIMEOUT} s"
tp_n=$(sed -n 's/^test result: .* \([0-9]*\) passed; \([0-9]*\) failed.*/\1/p' "$results/tests.log" | tail -n 1)
tf_n=$(sed -n 's/^test result: .* \([0-9]*\) passed; \([0-9]*\) failed.*/\2/p' "$results/tests.log" | tail -n 1)
if [ -z "$tp_n" ]; then
    # no libtest summary: crashed or timed out; count it as one failure
    tp_n=$(grep -c '^test .* \.\.\. ok$' "$results/tests.log")
    tf_n=$(($(grep -c '^test .* \.\.\. FAILED$' "$results/tests.log") + 1))
fi
[ $trc = 0 ] || [ "$tf_n" -gt 0 ] || tf_n=1
passed=$((passed + tp_n))
failed=$((failed + tf_n))
awk -v a="$t_tests0" -v b="$t_tests1" 'BEGIN { printf "tests: %.1f s (guest clock)\n", b - a }' >>"$results/timing"
echo "vcan: $passed passed, $failed failed" >"$results/summary"
rm -rf "$tmp"
echo "vcan-guest: done at $(uptime_s) s uptime: $(cat "$results/summary")"
if [ $failed = 0 ]; then echo 0 >"$results/rc"; else echo 1 >"$results/rc"; fi
sync
