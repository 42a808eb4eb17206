#!/bin/sh
# CTest's entry to the Blender round trips: skipped (exit 77) where Debian's
# blender is not installed. Usage: run.sh SPRUNE_EXE
command -v blender >/dev/null 2>&1 || { echo "blender is not installed: skipped"; exit 77; }
python=python3
[ -x /usr/bin/python3 ] && python=/usr/bin/python3  # Debian's, beside Blender's numpy
exec "$python" "$(dirname "$0")/check_roundtrip.py" "$@"
