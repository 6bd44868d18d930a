# Button board firmware: AVR image, host tests, host shared library for the simulator.
#   make            AVR image build/buttonboard.{elf,hex} and its size report
#   make test       host unit tests + fuzz driver (ASan, UBSan), the unit tests on the AVR
#                   under simavr, and the AVR image driven over its UART by libsimavr
#   make libfuzzer  the parser under libFuzzer (clang; ASan, UBSan) for LIBFUZZER_RUNS inputs
#   make host-lib   build/host/libbuttonboard.so (loaded by sim/dxlsim/button_board.py)
#   make bench      reply timing of the real AVR image (table + build/bench.json)
CORE_SRC := core/dxl_codec.c core/control_table.c core/board.c core/led.c
CORE_HDR := $(wildcard core/*.h) host/virtual_board.h
VB_SRC   := host/virtual_board.c
TEST_SRC := tests/core_tests.c tests/check.c
B := build

WARN := -std=c99 -Wall -Wextra -Werror -Wshadow -Wstrict-prototypes -Wmissing-prototypes -Wconversion -Wno-sign-conversion

# --- AVR: ATmega328P at 16 MHz --------------------------------------------------------
AVR_CC    := avr-gcc
# -O2, not -Os: at 1 Mbps a byte arrives every 160 cycles and the flash has room.
AVR_FLAGS := -mmcu=atmega328p -DF_CPU=16000000UL $(WARN) -ffunction-sections -fdata-sections
AVR_OPT   := -O2
AVR_LD    := -Wl,--gc-sections
FLASH_BYTES := 32768
RAM_BYTES   := 2048

# --- host ------------------------------------------------------------------------------
CC       ?= cc
SAN      := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
HOST_FLAGS := $(WARN) -O1 -g
SIMAVR   := simavr
FUZZ_ITERATIONS ?= 20000
CLANG    ?= clang
LIBFUZZER_RUNS ?= 1000000
LIBFUZZER_SEED ?= 18

.PHONY: all avr test unit fuzz libfuzzer avr-selftest avr-bus bench host-lib clean size
all: avr

avr: $(B)/buttonboard.hex size

$(B)/buttonboard.elf: $(CORE_SRC) avr/main.c avr/hal_avr.c avr/hal_avr.h $(CORE_HDR) Makefile | $(B)
	$(AVR_CC) $(AVR_FLAGS) $(AVR_OPT) $(AVR_LD) -o $@ $(CORE_SRC) avr/main.c avr/hal_avr.c

$(B)/buttonboard.hex: $(B)/buttonboard.elf
	avr-objcopy -O ihex -R .eeprom $< $@

# Prints the section sizes and what share of the ATmega328P they take.
size: $(B)/buttonboard.elf
	@avr-size $<
	@avr-size -A $< | awk -v F=$(FLASH_BYTES) -v R=$(RAM_BYTES) \
	  '$$1==".text"{t=$$2} $$1==".data"{d=$$2} $$1==".bss"{b=$$2} \
	   END{printf "ATmega328P flash: %d of %d bytes (%.1f%%), RAM (static): %d of %d bytes (%.1f%%)\n", \
	   t+d, F, 100*(t+d)/F, d+b, R, 100*(d+b)/R; if (t+d > F || d+b > R) exit 1}'

test: unit fuzz avr-selftest avr-bus host-lib

unit: $(B)/host/core_tests
	$<

fuzz: $(B)/host/fuzz_parser
	$< $(FUZZ_ITERATIONS)

$(B)/host/core_tests: $(CORE_SRC) $(VB_SRC) $(TEST_SRC) tests/host_main.c tests/check.h $(CORE_HDR) | $(B)/host
	$(CC) $(HOST_FLAGS) $(SAN) -o $@ $(CORE_SRC) $(VB_SRC) $(TEST_SRC) tests/host_main.c

$(B)/host/fuzz_parser: $(CORE_SRC) $(VB_SRC) tests/fuzz_parser.c $(CORE_HDR) | $(B)/host
	$(CC) $(HOST_FLAGS) $(SAN) -o $@ $(CORE_SRC) $(VB_SRC) tests/fuzz_parser.c

# Coverage-guided: libFuzzer mutates the inputs that reach new code (fixed seed, one process).
libfuzzer: $(B)/host/fuzz_parser_libfuzzer
	$< -runs=$(LIBFUZZER_RUNS) -seed=$(LIBFUZZER_SEED) -max_len=4096 -print_final_stats=1

$(B)/host/fuzz_parser_libfuzzer: $(CORE_SRC) $(VB_SRC) tests/fuzz_parser.c $(CORE_HDR) | $(B)/host
	$(CLANG) $(WARN) -O1 -g -DUSE_LIBFUZZER -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
	  -o $@ $(CORE_SRC) $(VB_SRC) tests/fuzz_parser.c

host-lib: $(B)/host/libbuttonboard.so

$(B)/host/libbuttonboard.so: $(CORE_SRC) $(VB_SRC) $(CORE_HDR) | $(B)/host
	$(CC) $(WARN) -O2 -fPIC -shared -o $@ $(CORE_SRC) $(VB_SRC)

# The same unit tests on the 8-bit target (int is 16 bits), run under simavr.
AVR_TEST_DEFS := -DDXL_RX_BODY_MAX=160u -DVB_OUT_MAX=160u -DVB_NO_HEAP
$(B)/avr_selftest.elf: $(CORE_SRC) $(VB_SRC) $(TEST_SRC) tests/avr_main.c tests/check.h $(CORE_HDR) Makefile | $(B)
	$(AVR_CC) $(AVR_FLAGS) -Os $(AVR_LD) $(AVR_TEST_DEFS) -Wl,-u,vfprintf -lprintf_min -o $@ \
	  $(CORE_SRC) $(VB_SRC) $(TEST_SRC) tests/avr_main.c

avr-selftest: $(B)/avr_selftest.elf
	@avr-size $<
	tests/run_simavr.sh $<

# The real AVR image on a simulated bus (libsimavr): UART, direction pin, button,
# LED, timing, EEPROM across an MCU reset.
$(B)/host/avr_bus_harness: tests/avr_bus_harness.c core/dxl_codec.c core/dxl_codec.h core/port.h | $(B)/host
	$(CC) -std=gnu99 -Wall -Wextra -Werror -O1 -I/usr/include/simavr -o $@ tests/avr_bus_harness.c core/dxl_codec.c -lsimavr

avr-bus: $(B)/host/avr_bus_harness $(B)/buttonboard.elf
	$< $(B)/buttonboard.elf

# Timing of the real image (table on stdout, JSON in build/bench.json) and its size.
bench: $(B)/host/avr_bus_harness $(B)/buttonboard.elf size
	@$< $(B)/buttonboard.elf $(B)/bench.json | grep -v '^Loaded'
	@echo "written: $(B)/bench.json"

$(B) $(B)/host:
	mkdir -p $@

clean:
	rm -rf $(B)
