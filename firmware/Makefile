# telearm-fw: firmware for an ATmega328P at 16 MHz, its host unit tests, fuzz target and simavr tests.
#   make            build build/telearm-fw.elf and .hex, print flash/RAM use
#   make test       host unit tests (cmake/ctest) + bounded fuzz run + simavr tests (pytest)
#   make fuzz       fuzz the parser for FUZZ_TIME seconds (default 60)
#   make flash      avrdude to an Uno/Nano on PORT (see README.md)
# Parts whose tools are missing print "skipped: ... missing" and do not fail the build, except under CI
# (the environment variable CI set, and not "0" or "false"): there a missing tool fails `make test`, so a
# green CI always means the firmware was built and tested.

ROOT     := $(abspath ..)
BUILD    := build
SRC      := src
MCU      := atmega328p
F_CPU    := 16000000UL
AVRCXX   ?= avr-g++
AVROBJCOPY ?= avr-objcopy
AVRSIZE  ?= avr-size
HOSTCC   ?= cc
CLANGXX  ?= clang++
PYTHON   ?= $(if $(wildcard $(ROOT)/.venv/bin/python),$(ROOT)/.venv/bin/python,python3)
PORT     ?= /dev/ttyACM0
FUZZ_RUNS ?= 500000
FUZZ_TIME ?= 60

# avr-g++ from Debian bookworm is GCC 5.4: C++14 (gnu++14) is the newest standard it knows.
AVROPT   ?= -O2
AVRFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) $(AVROPT) -std=gnu++14 -Wall -Wextra -Werror \
            -fno-exceptions -fno-rtti -fno-threadsafe-statics -ffunction-sections -fdata-sections \
            -fshort-enums
AVRLDFLAGS := -mmcu=$(MCU) -Wl,--gc-sections

FW_SRCS  := main.cpp uart.cpp servo.cpp hw_watchdog.cpp protocol.cpp limits.cpp controller.cpp
FW_HDRS  := $(wildcard $(SRC)/*.h)

# CI=true, CI=1, CI=yes...: strict; unset, empty, 0 or false: a missing tool is a friendly skip.
CI_STRICT := $(filter-out 0 false False FALSE,$(strip $(CI)))
# $(call skip,what is skipped and why): print it, and under CI fail.
skip = @echo "skipped: $(1)"$(if $(CI_STRICT), && echo "error: CI=$(CI) and a firmware part cannot run: $(1)" >&2 && exit 1)
MISSING_AVR := firmware image: avr-g++ (gcc-avr, avr-libc) missing
MISSING_FUZZ := fuzz run: clang with libFuzzer (clang, libclang-rt-14-dev) missing

HAVE_AVR    := $(shell command -v $(AVRCXX) >/dev/null 2>&1 && echo yes)
HAVE_SIMAVR := $(shell pkg-config --exists simavr 2>/dev/null && echo yes)
HAVE_CMAKE  := $(shell command -v cmake >/dev/null 2>&1 && echo yes)
HAVE_FUZZ   := $(shell printf 'extern "C" int LLVMFuzzerTestOneInput(const unsigned char*,unsigned long){return 0;}' \
                 | $(CLANGXX) -x c++ -fsanitize=fuzzer -o /dev/null - >/dev/null 2>&1 && echo yes)

.PHONY: all test host-test sim-test fuzz fuzz-check sim clean flash size

all: $(BUILD)/telearm-fw.elf $(BUILD)/telearm-fw.hex size

# ---- the firmware ------------------------------------------------------------------------------
define fw_variant
$(BUILD)/$(1)/%.o: $(SRC)/%.cpp $(FW_HDRS) Makefile
	@mkdir -p $$(dir $$@)
	$(AVRCXX) $(AVRFLAGS) $(2) -c $$< -o $$@
$(BUILD)/$(1).elf: $(addprefix $(BUILD)/$(1)/,$(FW_SRCS:.cpp=.o))
	$(AVRCXX) $(AVRLDFLAGS) $$^ -o $$@
endef
$(eval $(call fw_variant,telearm-fw,))
# The default firmware detaches every servo when its command watchdog expires; this build holds the last
# pulses instead (config.h TELEARM_TIMEOUT_HOLD). telearm-fw-detach names the default explicitly. The simavr
# tests check both timeout actions.
$(eval $(call fw_variant,telearm-fw-detach,-DTELEARM_TIMEOUT_DETACH=1))
$(eval $(call fw_variant,telearm-fw-hold,-DTELEARM_TIMEOUT_HOLD=1))
# A test build whose main loop hangs on a BEL byte: the simavr tests check the hardware watchdog with it.
$(eval $(call fw_variant,telearm-fw-hang,-DTELEARM_TEST_HANG=1))
# The same firmware at 1 Mbaud and 500 kbaud (config.h TELEARM_BAUD): simavr stream tests, bench/firmware.py.
$(eval $(call fw_variant,telearm-fw-1m,-DTELEARM_BAUD=1000000UL))
$(eval $(call fw_variant,telearm-fw-500k,-DTELEARM_BAUD=500000UL))
# 1 Mbaud for digital servos (config.h kMinPeriodUs 5 ms): bench/firmware.py's byte-to-pulse column for them.
$(eval $(call fw_variant,telearm-fw-1m-digital,-DTELEARM_BAUD=1000000UL -DTELEARM_MIN_PERIOD_US=5000))

$(BUILD)/telearm-fw.hex: $(BUILD)/telearm-fw.elf
	$(AVROBJCOPY) -O ihex -R .eeprom $< $@

size: $(BUILD)/telearm-fw.elf
	$(AVRSIZE) -C --mcu=$(MCU) $<

flash: $(BUILD)/telearm-fw.hex
	avrdude -p m328p -c arduino -P $(PORT) -b 115200 -U flash:w:$<:i

# ---- simavr harness ----------------------------------------------------------------------------
$(BUILD)/telearm-sim: sim/telearm_sim.c Makefile
	@mkdir -p $(BUILD)
	$(HOSTCC) -O2 -Wall -Wextra -std=gnu11 $(shell pkg-config --cflags simavr) $< -o $@ \
	  $(shell pkg-config --libs simavr) -lelf -lutil -lpthread

# cycles per program address while the busy pin is high (bench/firmware_profile.py reads it)
$(BUILD)/telearm-profile: sim/telearm_profile.c Makefile
	@mkdir -p $(BUILD)
	$(HOSTCC) -O2 -Wall -Wextra -std=gnu11 $(shell pkg-config --cflags simavr) $< -o $@ \
	  $(shell pkg-config --libs simavr) -lelf -lpthread

sim: $(BUILD)/telearm-sim

# ---- host unit tests ---------------------------------------------------------------------------
host-test:
ifeq ($(HAVE_CMAKE),yes)
	cmake -S tests -B $(BUILD)/host -DCMAKE_BUILD_TYPE=Debug >/dev/null
	cmake --build $(BUILD)/host -j2
	cd $(BUILD)/host && ctest --output-on-failure
else
	$(call skip,host unit tests: cmake missing)
endif

# ---- fuzzing -----------------------------------------------------------------------------------
$(BUILD)/fuzz_parser: fuzz/fuzz_parser.cpp fuzz/reference/protocol_v0.cpp fuzz/reference/protocol_v0.h \
                      $(SRC)/*.cpp $(FW_HDRS) Makefile
	@mkdir -p $(BUILD)
	$(CLANGXX) -std=c++14 -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined \
	  -I$(SRC) fuzz/fuzz_parser.cpp fuzz/reference/protocol_v0.cpp $(SRC)/protocol.cpp $(SRC)/limits.cpp \
	  $(SRC)/controller.cpp -o $@

# bounded run: new inputs go to build/fuzz-corpus, the checked-in seeds in fuzz/corpus stay as they are
fuzz-check:
ifeq ($(HAVE_FUZZ),yes)
	$(MAKE) $(BUILD)/fuzz_parser
	@mkdir -p $(BUILD)/fuzz-corpus
	@$(BUILD)/fuzz_parser -runs=$(FUZZ_RUNS) -max_len=600 -print_final_stats=1 $(FUZZ_FLAGS) \
	  $(BUILD)/fuzz-corpus fuzz/corpus >$(BUILD)/fuzz.log 2>&1; rc=$$?; \
	  grep -E '^Done|stat::number_of_executed_units' $(BUILD)/fuzz.log; \
	  if [ $$rc -ne 0 ]; then tail -40 $(BUILD)/fuzz.log; echo "fuzz: FAILED (exit $$rc, log $(BUILD)/fuzz.log)"; exit 1; fi
else
	$(call skip,$(MISSING_FUZZ))
endif

fuzz:
ifeq ($(HAVE_FUZZ),yes)
	$(MAKE) $(BUILD)/fuzz_parser
	@mkdir -p $(BUILD)/fuzz-corpus
	$(BUILD)/fuzz_parser -max_total_time=$(FUZZ_TIME) -max_len=600 -print_final_stats=1 \
	  $(BUILD)/fuzz-corpus fuzz/corpus
else
	@echo "skipped: fuzz: clang with libFuzzer (clang, libclang-rt-14-dev) missing"
endif

# ---- simavr tests ------------------------------------------------------------------------------
sim-test:
ifeq ($(HAVE_AVR)$(HAVE_SIMAVR),yesyes)
	$(MAKE) $(BUILD)/telearm-fw.elf $(BUILD)/telearm-fw-detach.elf $(BUILD)/telearm-fw-hang.elf \
	  $(BUILD)/telearm-fw-1m.elf $(BUILD)/telearm-fw-500k.elf $(BUILD)/telearm-sim
	cd $(ROOT) && $(PYTHON) -m pytest -q tests/firmware
else
	$(call skip,simavr tests: $(if $(HAVE_AVR),,avr-g++ )$(if $(HAVE_SIMAVR),,simavr/libsimavr-dev )missing)
endif

test: host-test fuzz-check sim-test
ifeq ($(HAVE_AVR),yes)
	$(MAKE) all
else
	$(call skip,$(MISSING_AVR))
endif

clean:
	rm -rf $(BUILD)
