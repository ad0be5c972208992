# Cortex-M4 image of the rig-controller firmware (the Nano 33 BLE class), for QEMU's mps2-an386 machine:
# build/cortex-m4/rig_cortex_m4.elf.  Debian's gcc-arm-none-eabi with libnewlib-arm-none-eabi and
# libstdc++-arm-none-eabi-newlib; run with qemu-system-arm (drivers/firmware_qemu.py).  From firmware/:
# make cortex-m4.  Fails when flash or static RAM exceed the nRF52840's (1 MB, 256 KB less STACK_RESERVE).
FLASH_BYTES   ?= 1048576
RAM_BYTES     ?= 262144
STACK_RESERVE ?= 16384
QUEUE_CAPACITY ?= 4096
CXX      := arm-none-eabi-g++
SIZE     := arm-none-eabi-size
BUILD    ?= ../build/cortex-m4
ELF      := $(BUILD)/rig_cortex_m4.elf
ARCH     := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
CXXFLAGS := $(ARCH) -DRIG_QUEUE_CAPACITY=$(QUEUE_CAPACITY) -std=c++17 -O2 \
            -Wall -Wextra -Werror -pedantic -Wshadow -fno-exceptions -fno-rtti -fno-threadsafe-statics \
            -ffunction-sections -fdata-sections -ffreestanding \
            $(if $(BOARD_MAX_STEP_RATE_HZ),-DRIG_BOARD_MAX_STEP_RATE_HZ=$(BOARD_MAX_STEP_RATE_HZ))
LDFLAGS  := $(ARCH) -nostartfiles -T cortex_m4.ld --specs=nano.specs --specs=nosys.specs -Wl,--gc-sections
SRCS     := ../src/protocol.cpp ../src/executor.cpp ../src/trigger.cpp ../src/probe_cal.cpp ../src/probe_stream.cpp \
            ../src/controller.cpp m4_hal.cpp clock.cpp stepper.cpp uart.cpp cxx_runtime.cpp startup.cpp main.cpp
HEADERS  := $(wildcard ../src/*.h) $(wildcard *.h)
OBJS     := $(patsubst %.cpp,$(BUILD)/%.o,$(notdir $(SRCS)))

.PHONY: all size clean

all: $(ELF) size

vpath %.cpp ../src .
$(BUILD)/%.o: %.cpp $(HEADERS) Makefile
	@mkdir -p $(BUILD)
	$(CXX) $(CXXFLAGS) -c $< -o $@

$(ELF): $(OBJS) cortex_m4.ld
	$(CXX) $(LDFLAGS) -o $@ $(OBJS)

# text (+ .ARM.exidx) + data go to flash; data + bss are static RAM.
size: $(ELF)
	@$(SIZE) $(ELF)
	@$(SIZE) -A $(ELF) | awk -v fl=$(FLASH_BYTES) -v ram=$(RAM_BYTES) -v res=$(STACK_RESERVE) \
	  '$$1==".text"||$$1==".ARM.exidx"{t+=$$2} $$1==".data"{d=$$2} $$1==".bss"{b=$$2} END{ \
	   f=t+d; r=d+b; printf "flash %d / %d bytes (%.1f%%), static RAM %d / %d bytes (%.1f%%), stack room %d\n", \
	   f, fl, 100*f/fl, r, ram, 100*r/ram, ram-r; \
	   if (f>fl) {print "error: flash use exceeds the chip"; exit 1} \
	   if (r+res>ram) {print "error: static RAM leaves less than " res " bytes for the stack"; exit 1}}'

clean:
	rm -rf $(BUILD)
