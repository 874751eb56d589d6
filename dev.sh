#!/usr/bin/env bash
# DualPose developer entry point: sets everything up, then runs the app or the tests.
#
#   ./dev.sh run [FILE]   install what is missing, then start DualPose (demo character by default)
#   ./dev.sh test [ARGS]  install what is missing, then ruff, import-linter and the whole pytest suite
#   ./dev.sh setup        only install
#   ./dev.sh lock         renew constraints.txt, the pinned versions the two commands install
#
# Python packages go into .venv beside this script.  On Debian/Ubuntu the Qt xcb libraries and
# Xvfb are installed with apt-get when missing and we are root; otherwise the exact command to run
# is printed.  Set PYTHON=/path/to/python3.x to choose the interpreter (3.10-3.13).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$here"
venv="$here/.venv"

say() { printf '[dualpose] %s\n' "$*" >&2; }

# Debian package names needed by Qt's xcb platform plugin, VTK's GL and the headless test tier.
DEB_PACKAGES=(xvfb xauth libxcb-cursor0 libxkbcommon-x11-0 libxcb-icccm4 libxcb-image0 libxcb-keysyms1
  libxcb-randr0 libxcb-render-util0 libxcb-xinerama0 libxcb-xkb1 libxcb-shape0 libxcb-xfixes0
  libegl1 libgl1 libglx-mesa0 libgl1-mesa-dri libfontconfig1 libdbus-1-3 libxrender1 libxi6
  libsm6 libice6 libxext6 libxt6)

# Install the Debian packages named that are missing (as root, with apt-get), or print the
# command that does; fails when some stay missing or this is no Debian-like system.
apt_packages() {
  [ "$(uname -s)" = "Linux" ] && command -v dpkg-query >/dev/null 2>&1 || return 1
  local missing=()
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null 2>&1; then
    say "installing system packages: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >&2
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
  else
    say "missing system packages: ${missing[*]}"
    say "install them with:  sudo apt-get install ${missing[*]}"
    return 1
  fi
}

system_packages() {
  [ "$(uname -s)" = "Linux" ] || return 0
  command -v dpkg-query >/dev/null 2>&1 || { say "not a Debian-like system: install Xvfb and Qt's xcb libraries with your package manager"; return 0; }
  apt_packages "${DEB_PACKAGES[@]}" || say "(continuing; the GUI and its tests need them)"
}

pick_python() {
  if [ -n "${PYTHON:-}" ]; then echo "$PYTHON"; return; fi
  for c in python3.13 python3.12 python3.11 python3.10 python3; do
    if command -v "$c" >/dev/null 2>&1 && "$c" -c 'import sys; sys.exit(not ((3,10) <= sys.version_info[:2] <= (3,13)))' 2>/dev/null; then
      echo "$c"; return
    fi
  done
  say "no Python 3.10-3.13 found: install one (e.g. apt-get install python3 python3-venv) or set PYTHON="
  exit 1
}

# constraints.txt pins every Python package (and pip) to the versions the suite last passed with,
# so that the same two commands keep working on a later day; pyproject.toml keeps ranges for
# people who install DualPose into their own environment.  `./dev.sh lock` renews it.
LOCK="$here/constraints.txt"

# The lock's pins are wheels for the Python versions its header names; another interpreter
# installs from pyproject's ranges instead (and says so).
lock_fits() {
  [ -f "$LOCK" ] || return 1
  local lo hi
  lo="$(sed -n 's/^# python: \([0-9.]*\)-\([0-9.]*\)$/\1/p' "$LOCK")"
  hi="$(sed -n 's/^# python: \([0-9.]*\)-\([0-9.]*\)$/\2/p' "$LOCK")"
  [ -n "$lo" ] && [ -n "$hi" ] || return 1
  "$venv/bin/python" - "$lo" "$hi" <<'PY'
import sys
lo, hi = (tuple(int(x) for x in a.split(".")) for a in sys.argv[1:3])
sys.exit(not (lo <= sys.version_info[:2] <= hi))
PY
}

python_packages() {
  local stamp="$venv/.dualpose-stamp" want
  want="$(cat pyproject.toml "$LOCK" 2>/dev/null | sha256sum | cut -d' ' -f1)"
  if [ -x "$venv/bin/python" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    return 0
  fi
  if [ ! -x "$venv/bin/python" ]; then
    local py; py="$(pick_python)"
    say "creating virtual environment with $py"
    "$py" -m venv "$venv" || { say "python venv failed: on Debian/Ubuntu run  apt-get install python3-venv"; exit 1; }
  fi
  local pin=()
  if lock_fits; then
    pin=(-c "$LOCK")
  else
    say "constraints.txt does not cover $("$venv/bin/python" -V): installing the newest versions pyproject.toml allows"
  fi
  say "installing Python packages (first run takes a minute)"
  "$venv/bin/python" -m pip install -q --upgrade "${pin[@]}" pip >&2
  "$venv/bin/python" -m pip install -q "${pin[@]}" -e ".[test]" >&2
  echo "$want" > "$stamp"
}

# Resolve the newest versions pyproject.toml allows in a scratch environment and write them to
# constraints.txt (run the test command afterwards, and commit the file when it passes).
lock() {
  local py tmp; py="$(pick_python)"; tmp="$(mktemp -d)"
  say "resolving the newest allowed versions with $py"
  "$py" -m venv "$tmp/venv"
  "$tmp/venv/bin/python" -m pip install -q --upgrade pip >&2
  "$tmp/venv/bin/python" -m pip install -q -e ".[test]" >&2  # editable: leaves no build/ here
  {
    echo "# Versions ./dev.sh installs (pip -c); renew with ./dev.sh lock, then ./dev.sh test."
    echo "# python: $("$tmp/venv/bin/python" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')-3.13"
    "$tmp/venv/bin/python" -m pip freeze --all | grep -i '^pip=='
    "$tmp/venv/bin/python" -m pip freeze --exclude dualpose
  } > "$tmp/constraints.txt"
  mv "$tmp/constraints.txt" "$LOCK"
  rm -rf "$tmp"
  say "wrote $LOCK; run ./dev.sh test, and commit it when the suite passes"
}

setup() { system_packages; python_packages; }

# The Khronos glTF validator (npm gltf-validator) judges exported files in the tests; it goes into
# .tools/ (gitignored), with Debian's nodejs and npm when they are missing and we are root;
# without npm the export test skips and says why.
GLTF_VALIDATOR_VERSION=2.0.0-dev.3.10  # the version the export tests were written against
gltf_validator() {
  local dir="$here/.tools/gltf-validator"
  grep -qs "\"version\": \"$GLTF_VALIDATOR_VERSION\"" "$dir/node_modules/gltf-validator/package.json" &&
    return 0
  if ! command -v npm >/dev/null 2>&1 || ! command -v node >/dev/null 2>&1; then
    apt_packages nodejs npm || true
  fi
  if ! command -v npm >/dev/null 2>&1 || ! command -v node >/dev/null 2>&1; then
    say "npm/node missing: the glTF export test will skip the Khronos validator (install nodejs npm)"
    return 0
  fi
  say "installing the Khronos glTF validator into .tools/gltf-validator"
  mkdir -p "$dir"
  npm install --prefix "$dir" --no-audit --no-fund --silent \
    "gltf-validator@$GLTF_VALIDATOR_VERSION" >&2 ||
    say "npm install gltf-validator failed: the glTF export test will fail until it is installed"
}

cmd="${1:-run}"; [ $# -gt 0 ] && shift
case "$cmd" in
  setup) setup ;;
  lock) lock ;;
  run)
    setup
    exec "$venv/bin/dualpose" "$@"
    ;;
  test)
    setup
    gltf_validator
    export QT_API=pyside6
    # tells tests/test_constraints.py to check that the installed versions are the pinned ones
    if lock_fits; then export DUALPOSE_LOCKED=1; fi
    say "ruff"
    "$venv/bin/ruff" check app geometry widgets resources tests
    say "import-linter"
    "$venv/bin/lint-imports" --no-cache
    say "pytest"
    set +e
    "$venv/bin/python" -m pytest "$@"
    rc=$?
    set -e
    exit $rc
    ;;
  *) say "usage: ./dev.sh run [FILE] | ./dev.sh test [PYTEST ARGS] | ./dev.sh setup | ./dev.sh lock"; exit 2 ;;
esac
