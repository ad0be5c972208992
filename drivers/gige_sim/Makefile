# The virtual-flume GigE Vision camera simulator (C, against libaravis-0.8): build/tankside-gige-sim.
# Needs libaravis-dev and libusb-1.0-0-dev (aravis-0.8.pc requires libusb-1.0.pc): docker/system-deps.sh.
CC      ?= cc
CFLAGS  ?= -std=gnu11 -O3 -fno-math-errno -Wall -Wextra -Werror -Wshadow
BUILD   := build
ARAVIS_CFLAGS := $(shell pkg-config --cflags aravis-0.8)
ARAVIS_LIBS   := $(shell pkg-config --libs aravis-0.8)

.PHONY: all clean
all: $(BUILD)/tankside-gige-sim

# -rdynamic: libaravis' getifaddrs() calls resolve to this program's (one loopback address per camera).
$(BUILD)/tankside-gige-sim: gige_sim.c
	@mkdir -p $(BUILD)
	@pkg-config --exists aravis-0.8 || { echo "aravis-0.8 not found: install libaravis-dev libusb-1.0-0-dev (docker/system-deps.sh)" >&2; exit 1; }
	$(CC) $(CFLAGS) $(ARAVIS_CFLAGS) -rdynamic -o $@ gige_sim.c $(ARAVIS_LIBS) -ldl -lm -pthread

clean:
	rm -rf $(BUILD)
