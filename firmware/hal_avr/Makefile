# Arduino Mega 2560 image of the rig-controller firmware: build/avr/rig_mega2560.{elf,hex}.
# avr-gcc from Debian (gcc-avr avr-libc binutils-avr).  Fails when flash or static RAM exceed the
# chip (static RAM keeps STACK_RESERVE bytes free for the stack).  From firmware/: make avr.
MCU           ?= atmega2560
F_CPU         ?= 16000000UL
FLASH_BYTES   ?= 253952   # 256 KB minus the 8 KB boot section of the Arduino bootloader
RAM_BYTES     ?= 8192
# The stack is painted at reset and its high-water mark read under simavr: 405 B after a ramp run, protocol
# traffic, a trigger train and a probe calibration (tests/firmware/test_avr_build.py), 511 B streaming the rig's
# fastest plan at 50 kHz peaks with a 100 fps trigger and the LED clock (tests/firmware/test_streamed_plans.py;
# 519 B before the LED clock moved to Timer5).  Every interrupt frame nested at once adds at most 77 B more: 768 B
# keeps ~180 B beyond that (frames are decoded in place and streamed out with no frame-sized buffers; the step
# ring of the fast step path came out of the old 1024 B reserve).
STACK_RESERVE ?= 768
# 418 segments of 13 B (5434 B): 2.0 s of the rig's fastest plan (6 Hz at 100 mm/s, ~208 segments/s); 440 until
# the step ring grew to 256 entries (512 B), 420 until the camera trigger kept its edge times by addition (28 B).
QUEUE_CAPACITY ?= 418
CXX      := avr-g++
OBJCOPY  := avr-objcopy
SIZE     := avr-size
BUILD    ?= ../build/avr
ELF      := $(BUILD)/rig_mega2560.elf
HEX      := $(BUILD)/rig_mega2560.hex
CXXFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DRIG_QUEUE_CAPACITY=$(QUEUE_CAPACITY) -DRIG_PROBE_MAX_CHANNELS=1 -std=gnu++1z -Os \
            -Wall -Wextra -Werror -pedantic -Wshadow -fno-exceptions -fno-rtti \
            -fno-threadsafe-statics -ffunction-sections -fdata-sections -isystem compat \
            $(if $(BOARD_MAX_STEP_RATE_HZ),-DRIG_BOARD_MAX_STEP_RATE_HZ=$(BOARD_MAX_STEP_RATE_HZ))
LDFLAGS  := -mmcu=$(MCU) -Wl,--gc-sections
SRCS     := ../src/protocol.cpp ../src/executor.cpp ../src/trigger.cpp ../src/probe_cal.cpp ../src/probe_stream.cpp \
            ../src/controller.cpp avr_hal.cpp clock.cpp stepper.cpp uart.cpp cxx_runtime.cpp main.cpp
HEADERS  := $(wildcard ../src/*.h) $(wildcard *.h) $(wildcard compat/*)
OBJS     := $(patsubst %.cpp,$(BUILD)/%.o,$(notdir $(SRCS))) $(BUILD)/ramp_fill.o

.PHONY: all size clean sim

all: $(HEX) size

vpath %.cpp ../src .
$(BUILD)/%.o: %.cpp $(HEADERS) Makefile
	@mkdir -p $(BUILD)
	$(CXX) $(CXXFLAGS) -c $< -o $@

# The ramp loop of the fast step path in assembly (Executor::fill_ring, RampBatch in ../src/executor.h).
$(BUILD)/ramp_fill.o: ramp_fill.S Makefile
	@mkdir -p $(BUILD)
	$(CXX) -mmcu=$(MCU) -c $< -o $@

$(ELF): $(OBJS)
	$(CXX) $(LDFLAGS) -o $@ $(OBJS)

$(HEX): $(ELF)
	$(OBJCOPY) -O ihex -R .eeprom $< $@

# text+data go to flash; data+bss are static RAM.
size: $(ELF)
	@$(SIZE) $(ELF)
	@$(SIZE) -A $(ELF) | awk -v fl=$(FLASH_BYTES) -v ram=$(RAM_BYTES) -v res=$(STACK_RESERVE) \
	  '$$1==".text"{t=$$2} $$1==".data"{d=$$2} $$1==".bss"{b=$$2} END{ \
	   f=t+d; r=d+b; printf "flash %d / %d bytes (%.1f%%), static RAM %d / %d bytes (%.1f%%), stack room %d\n", \
	   f, fl, 100*f/fl, r, ram, 100*r/ram, ram-r; \
	   if (f>fl) {print "error: flash use exceeds the chip"; exit 1} \
	   if (r+res>ram) {print "error: static RAM leaves less than " res " bytes for the stack"; exit 1}}'

# `make BUILD=../build/avr-bench BOARD_MAX_STEP_RATE_HZ=200000` builds an image with the ceiling lifted, for
# drivers/firmware_bench.py to find the real one (the shipped image keeps board.h's measured figure).
# Simulator runner (host gcc + Debian's libsimavr-dev, libelf-dev): $(BUILD)/rig_avr_sim.
sim: $(BUILD)/rig_avr_sim
$(BUILD)/rig_avr_sim: simavr/rig_avr_sim.c
	@mkdir -p $(BUILD)
	gcc -O2 -Wall -Wextra -Werror -o $@ $< $$(pkg-config --cflags simavr) -lsimavr -lelf

clean:
	rm -rf $(BUILD)
