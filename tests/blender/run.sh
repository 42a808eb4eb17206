#!/bin/sh
# CTest's entry to the Blender tests: skipped (exit 77) where Debian's
# blender is not installed. Usage: run.sh SCRIPT SPRUNE_EXE [ARGS...]
# (SCRIPT: check_roundtrip.py or check_cycles.py, in this folder).
command -v blender >/dev/null 2>&1 || { echo "blender is not installed: skipped"; exit 77; }
python=python3
[ -x /usr/bin/python3 ] && python=/usr/bin/python3  # Debian's, beside Blender's numpy
script=$1
shift
exec "$python" "$(dirname "$0")/$script" "$@"
