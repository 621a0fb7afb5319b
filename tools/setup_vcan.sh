#!/usr/bin/env bash
# Create and bring up a virtual SocketCAN interface (default vcan0) for bench
# runs of `cvtbench plant`, `cvtbench ecu` and `cvtbench hil`.
#   sudo tools/setup_vcan.sh [NAME]
# Exits 0 when NAME is up, 1 with a one-line reason otherwise.
set -u
name="${1:-vcan0}"

say() { echo "setup_vcan: $*" >&2; }

if [ "$(uname -s)" != "Linux" ]; then
  say "SocketCAN needs Linux; use 'cvtbench bus-server' (python-can-remote) instead"; exit 1
fi
if ! command -v ip >/dev/null 2>&1; then
  say "the 'ip' command (iproute2) is missing: apt-get install iproute2"; exit 1
fi
if ip link show "$name" >/dev/null 2>&1; then
  ip link set up "$name" 2>/dev/null || { say "$name exists but cannot be brought up (need root?)"; exit 1; }
  say "$name is up"; exit 0
fi
if [ "$(id -u)" != 0 ]; then
  say "creating $name needs root: sudo $0 $name"; exit 1
fi
if ! modprobe vcan 2>/dev/null && ! grep -qw vcan /proc/modules 2>/dev/null; then
  if ! python3 -c 'import socket,sys; socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)' 2>/dev/null; then
    say "this kernel has no SocketCAN (no AF_CAN / vcan module): use 'cvtbench bus-server' and --interface remote"
    exit 1
  fi
fi
if ! ip link add dev "$name" type vcan 2>/dev/null; then
  say "cannot create $name: the kernel has no vcan support (modprobe vcan failed)"; exit 1
fi
ip link set up "$name" || { say "cannot bring $name up"; exit 1; }
say "$name is up"
