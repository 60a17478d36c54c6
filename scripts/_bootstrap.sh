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
      "$candidate" -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
      PYTHON="$candidate"
      break
    fi
  done
fi
if [ -z "$PYTHON" ]; then
  echo "orca-env needs Python >= 3.11; set PYTHON=/path/to/python3.11" >&2
  exit 1
fi
VENV="${ORCA_ENV_VENV:-$ROOT/.venv}"
if [ ! -x "$VENV/bin/python" ]; then
  echo "creating virtual environment $VENV"
  "$PYTHON" -m venv "$VENV"
fi
key="$(cat pyproject.toml requirements/constraints.txt | sha256sum | cut -c1-16)"
# The stamp names the extras installed for this key; a command whose extras are among them
# installs nothing, and one that needs more installs the union (so ./scripts/main after
# ./scripts/test does not reinstall, nor the other way round).
installed=""
for found in "$VENV"/.orca-env-installed-"$key"-*; do
  [ -f "$found" ] && installed="${found##*-installed-"$key"-}"
done
missing=""
if [ -z "$installed" ]; then
  missing="yes"
else
  for extra in ${extras//,/ }; do
    case ",$installed," in *",$extra,"*) ;; *) missing="yes" ;; esac
  done
fi
if [ -n "$missing" ]; then
  union="$(printf '%s\n' ${installed//,/ } ${extras//,/ } | sed '/^core$/d;/^$/d' | sort -u | paste -sd, -)"
  spec="."
  [ -n "$union" ] && spec=".[$union]"
  echo "installing orca-env$([ -n "$union" ] && echo "[$union]") with pinned dependencies into $VENV" \
    "(first time, on 2 cores: about 0.5 to 1.5 minutes for the package, 2 to 3 with the test extras)"
  started=$SECONDS
  # pip's own lines, less the packages already there (pip's exit status is kept: pipefail)
  "$VENV/bin/python" -m pip install --disable-pip-version-check --progress-bar off \
    -c requirements/constraints.txt -e "$spec" 2>&1 | awk '!/^Requirement already satisfied/'
  rm -f "$VENV"/.orca-env-installed-*
  touch "$VENV/.orca-env-installed-$key-${union:-core}"
  echo "installed in $((SECONDS - started)) s"
fi
export PATH="$VENV/bin:$PATH"
export MPLBACKEND=Agg
