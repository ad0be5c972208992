#!/usr/bin/env bash
# Installs the system packages Tankside's tests and tools need, only when missing.
# Debian/Ubuntu (apt-get); run as root.  Safe to run repeatedly.
set -euo pipefail
need=()
have() { command -v "$1" >/dev/null 2>&1; }
have g++ || need+=(g++)
have make || need+=(make)
# Browser tests (tests/web) drive Debian's headless chromium over the DevTools protocol.
have chromium || need+=(chromium)
# The pages' plotting library (uPlot) comes from the npm registry: `npm ci` (Makefile) needs node and npm.
have node || need+=(nodejs)
have npm || need+=(npm)
# Cameras (drivers/cameras/aravis.py): Aravis GenICam bindings, its fake GigE camera, and what
# PyGObject (<3.51, built from source into the venv) needs to compile.
have arv-fake-gv-camera-0.8 || need+=(aravis-tools)
[ -e /usr/lib/x86_64-linux-gnu/girepository-1.0/Aravis-0.8.typelib ] || \
  ls /usr/lib/*/girepository-1.0/Aravis-0.8.typelib >/dev/null 2>&1 || need+=(gir1.2-aravis-0.8)
have pkg-config || need+=(pkg-config)
pkg-config --exists gobject-introspection-1.0 2>/dev/null || need+=(libgirepository1.0-dev)
pkg-config --exists cairo 2>/dev/null || need+=(libcairo2-dev)
# Virtual-flume GigE Vision cameras (drivers/gige_sim, C against libaravis; `tankside sim gige`):
# aravis-0.8.pc requires libusb-1.0.pc, which Debian's libaravis-dev does not pull in.
have cc || need+=(gcc)
pkg-config --exists libusb-1.0 2>/dev/null || need+=(libusb-1.0-0-dev)
[ -e /usr/include/aravis-0.8/arvgvfakecamera.h ] || need+=(libaravis-dev)
# Arduino Mega 2560 firmware image (firmware/hal_avr) and its simavr run (tests/firmware/test_avr_build.py).
have avr-g++ || need+=(gcc-avr)
have avr-size || need+=(binutils-avr)
[ -e /usr/lib/avr/include/avr/io.h ] || need+=(avr-libc)
have simavr || need+=(simavr)
[ -e /usr/include/simavr/sim_avr.h ] || need+=(libsimavr-dev)
[ -e /usr/include/libelf.h ] || [ -e /usr/include/gelf.h ] || need+=(libelf-dev)
# Cortex-M4 firmware image (firmware/hal_m4: make -C firmware cortex-m4) and its QEMU run (mps2-an386;
# tests/firmware/test_m4_build.py, tankside firmware bench --board cortex-m4).  newlib and libstdc++ are only
# recommended by gcc-arm-none-eabi, so named here (installs run with --no-install-recommends).
have arm-none-eabi-g++ || need+=(gcc-arm-none-eabi)
[ -e /usr/lib/arm-none-eabi/newlib/libc.a ] || need+=(libnewlib-arm-none-eabi)
[ -d /usr/include/newlib/c++ ] || need+=(libstdc++-arm-none-eabi-newlib)  # the C++ headers (<cstdint>, ...)
have qemu-system-arm || need+=(qemu-system-arm)
if [ ${#need[@]} -eq 0 ]; then exit 0; fi
if [ "$(id -u)" != 0 ] || ! have apt-get; then
  echo "system-deps: missing ${need[*]} and cannot apt-get them here (need root on Debian)" >&2
  exit 1
fi
echo "system-deps: installing ${need[*]}"
apt-get update -qq
DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need[@]}"
