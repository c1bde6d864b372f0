#!/usr/bin/env bash
# Set up a fresh machine: LLVM 19 for Mitsuba, a .venv with CPU torch and this package.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! ls /usr/lib/*/libLLVM-19*.so* /usr/lib/*/libLLVM.so.19* >/dev/null 2>&1; then
    SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libllvm19 >/dev/null
fi
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
.venv/bin/python -m pip install -q torch==2.13.0
# Ray (python -m bench.refine --backend ray) is optional: installed in CI (CI=true), where its
# test must run, or with SLN_WITH_RAY=1.
EXTRAS="test"
if [ "${CI:-}" = "true" ] || [ "${SLN_WITH_RAY:-}" = "1" ]; then EXTRAS="test,ray"; fi
.venv/bin/python -m pip install -q -e ".[$EXTRAS]"
