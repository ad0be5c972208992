# Host build of the rig firmware logic: unit tests and the simulator.  Outputs in firmware/build/.
CXX      ?= g++
CXXFLAGS ?= -std=c++17 -O2 -Wall -Wextra -Werror -pedantic -Wshadow
BUILD    := build
CORE     := src/protocol.cpp src/executor.cpp src/trigger.cpp src/probe_cal.cpp src/probe_stream.cpp src/controller.cpp
HEADERS  := $(wildcard src/*.h) $(wildcard tests/*.h) $(wildcard sim/*.h)

.PHONY: all test clean avr avr-sim cortex-m4
all: $(BUILD)/firmware_tests $(BUILD)/rig_sim

$(BUILD)/firmware_tests: $(CORE) tests/test_main.cpp $(HEADERS)
	@mkdir -p $(BUILD)
	$(CXX) $(CXXFLAGS) -o $@ $(CORE) tests/test_main.cpp

$(BUILD)/rig_sim: $(CORE) sim/rig_sim.cpp $(HEADERS)
	@mkdir -p $(BUILD)
	$(CXX) $(CXXFLAGS) -pthread -o $@ $(CORE) sim/rig_sim.cpp

test: $(BUILD)/firmware_tests
	$(BUILD)/firmware_tests vectors

# Arduino Mega 2560 image (avr-gcc): build/avr/rig_mega2560.{elf,hex}, size check; see hal_avr/Makefile.
avr:
	$(MAKE) -C hal_avr

# simavr runner for the AVR image: build/avr/rig_avr_sim (tests/firmware/test_avr_build.py).
avr-sim:
	$(MAKE) -C hal_avr sim

# Cortex-M4 image for QEMU's mps2-an386 (arm-none-eabi-gcc): build/cortex-m4/rig_cortex_m4.elf, size check;
# see hal_m4/Makefile.  Run under qemu-system-arm by drivers/firmware_qemu.py (tests/firmware/test_m4_build.py).
cortex-m4:
	$(MAKE) -C hal_m4

clean:
	rm -rf $(BUILD)
