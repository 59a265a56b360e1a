#!/bin/sh
# Set up cablecap in this clone: a virtual environment .venv on a Python >= 3.12, with
# cablecap installed into it (editable) and the optional extras named in $1.
#
#   sh scripts/bootstrap.sh              # cablecap alone (the main job: cablecap paper)
#   sh scripts/bootstrap.sh test,docs    # and what the tests and the docs build need
#   sh scripts/bootstrap.sh --which      # only print the Python it would use
#
# then `. .venv/bin/activate`. It is what the README's two commands and CI (.ci/run) call.
#
# Which Python: $CABLECAP_PYTHON if set; else the first of python3.13, python3.12 and
# python3 on PATH that runs and is >= 3.12; else the newest >= 3.12 under pyenv's
# versions folder. "Runs" matters: a pyenv shim (python3.12) is on PATH even when no
# 3.12 is selected, and answers "command not found" when called. cablecap needs 3.12:
# jaxlib >= 0.11.1 (batched LAPACK calls from several threads without a deadlock) has
# wheels for Python >= 3.12 only.
#
# Run it again at will: an existing .venv on a Python >= 3.12 is kept, and pip runs only
# when the extras or pyproject.toml changed since the last install.
set -eu
cd "$(dirname "$0")/.."

extras="${1:-}"
venv=.venv

say() { echo "bootstrap: $*" >&2; }

# Whether "$1" runs, is >= 3.12 and can make a virtual environment with pip in it.
is_recent() {
    "$1" -c 'import sys, venv, ensurepip; sys.exit(sys.version_info < (3, 12))' \
        >/dev/null 2>&1
}

find_python() {
    if [ -n "${CABLECAP_PYTHON:-}" ]; then
        if is_recent "$CABLECAP_PYTHON"; then
            echo "$CABLECAP_PYTHON"
            return 0
        fi
        say "CABLECAP_PYTHON=$CABLECAP_PYTHON is not a Python >= 3.12 with venv and ensurepip"
        return 1
    fi
    for candidate in python3.13 python3.12 python3; do
        if command -v "$candidate" >/dev/null 2>&1 && is_recent "$candidate"; then
            command -v "$candidate"
            return 0
        fi
    done
    root="$(pyenv root 2>/dev/null || true)"
    root="${root:-${PYENV_ROOT:-$HOME/.pyenv}}"
    [ -d "$root/versions" ] || return 1
    # Newest first (sort -V orders version numbers: 3.13.0 before 3.12.1).
    for candidate in $(find "$root/versions" -mindepth 3 -maxdepth 3 -path '*/bin/python3.*' \
        2>/dev/null | grep -E '/python3\.[0-9]+$' | sort -V -r); do
        if is_recent "$candidate"; then
            echo "$candidate"
            return 0
        fi
    done
    return 1
}

if [ "$extras" = --which ]; then
    find_python
    exit
fi

if [ -x "$venv/bin/python" ] && is_recent "$venv/bin/python"; then
    say "using the virtual environment $venv ($("$venv/bin/python" -V 2>&1))"
else
    if ! python="$(find_python)"; then
        say "no Python >= 3.12 found (tried \$CABLECAP_PYTHON, python3.13, python3.12 and" \
            "python3 on PATH, and \$(pyenv root)/versions/*/bin/python3.*): install one, or" \
            "set CABLECAP_PYTHON to its path"
        exit 1
    fi
    say "creating $venv with $python ($("$python" -V 2>&1))"
    "$python" -m venv --clear "$venv"
    "$venv/bin/python" -m pip install --quiet --upgrade pip
fi

target=.
[ -z "$extras" ] || target=".[$extras]"
# What was installed, and from which pyproject.toml: the same again installs nothing.
stamp="$venv/.cablecap-install${extras:+-$extras}"
want="$(cksum < pyproject.toml)"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
    say "cablecap$([ -z "$extras" ] || echo "[$extras]") is installed"
    exit 0
fi
say "installing cablecap$([ -z "$extras" ] || echo "[$extras]") into $venv" \
    "(a few minutes the first time)"
"$venv/bin/python" -m pip install --quiet -e "$target"
echo "$want" > "$stamp"
