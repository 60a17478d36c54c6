# Sourced by scripts/main and scripts/test: make the virtual environment and install the pinned
# dependencies once (again only when pyproject.toml or the constraints change).
# Usage: source scripts/_bootstrap.sh EXTRAS   (EXTRAS: "" for the package alone, or e.g. "dev,train,ray")
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
extras="${1:-}"
PYTHON="${PYTHON:-}"
if [ -z "$PYTHON" ]; then
  for candidate in python3.11 python3 python; do
    if command -v "$candidate" >/dev/null 2>&1 &&
      "$candidate" -c 'import sys; sys.exit(sys.version_info < (3, 10))' 2>/dev/null; then
      PYTHON="$candidate"
      break
    fi
  done
fi
if [ -z "$PYTHON" ]; then
  echo "orca-env needs Python >= 3.10 (3.11 recommended); set PYTHON=/path/to/python" >&2
  exit 1
fi
VENV="${ORCA_ENV_VENV:-$ROOT/.venv}"
if [ ! -x "$VENV/bin/python" ]; then
  echo "creating virtual environment $VENV"
  "$PYTHON" -m venv "$VENV"
fi
key="$(cat pyproject.toml requirements/constraints.txt | sha256sum | cut -c1-16)"
stamp="$VENV/.orca-env-installed-$key-${extras:-core}"
if [ ! -f "$stamp" ]; then
  spec="."
  [ -n "$extras" ] && spec=".[$extras]"
  echo "installing orca-env$([ -n "$extras" ] && echo "[$extras]") with pinned dependencies"
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check \
    -c requirements/constraints.txt -e "$spec"
  rm -f "$VENV"/.orca-env-installed-*
  touch "$stamp"
fi
export PATH="$VENV/bin:$PATH"
export MPLBACKEND=Agg
