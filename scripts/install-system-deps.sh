#!/usr/bin/env bash
# Installs the Debian packages that the firmware build and its emulator tests need, and the browser (chromium)
# that the live view's tests drive headless, when they are missing.
# Runs apt-get as root (CI) or through password-less sudo; otherwise says what to install and carries on:
# the firmware tests then skip with that reason, and the Python tests still run.
# Under CI (the environment variable CI set, and not "0" or "false") a package that cannot be installed is
# an error instead: a green CI must mean the firmware was really built and tested.
set -u
PKGS=(gcc-avr avr-libc binutils-avr simavr libsimavr-dev libelf-dev pkg-config cmake g++ libgtest-dev clang libclang-rt-14-dev
  chromium)

case "${CI:-}" in
  "" | 0 | false | False | FALSE) strict="" ;;
  *) strict=yes ;;
esac

# give_up MESSAGE: a note and carry on (a user's machine), or an error (CI).
give_up() {
  if [ -n "$strict" ]; then
    echo "error: $1 (CI=$CI: the firmware and browser tests must run)" >&2
    exit 1
  fi
  echo "note: $1; they will be skipped" >&2
  exit 0
}

missing_packages() {
  local p
  for p in "${PKGS[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || echo "$p"
  done
}

mapfile -t missing < <(missing_packages)
[ ${#missing[@]} -eq 0 ] && exit 0
if [ "$(id -u)" -eq 0 ]; then SUDO=""; elif sudo -n true 2>/dev/null; then SUDO="sudo -n"; else
  give_up "firmware tests need: ${missing[*]} (apt-get install them)"
fi
echo "installing system packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq && $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null \
  || give_up "apt-get failed to install ${missing[*]}"
mapfile -t still < <(missing_packages)
[ ${#still[@]} -eq 0 ] || give_up "still not installed after apt-get: ${still[*]}"
exit 0
