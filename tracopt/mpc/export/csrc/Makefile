# Makefile of the C controller exported by tracopt (tracopt.mpc.export_c).
#
#   make            the controller library libtracopt_mpc.a and the demo (./demo)
#   make run        build and run the demo (closed loop against the C plant)
#   make shared     libtracopt_mpc.so (the library + tracopt_mpc_clock.o, position
#                   independent; what tracopt.mpc.CController loads)
#   make symbols    the undefined symbols of the linked controller objects (no
#                   malloc, calloc, realloc or free may be among them)
#   make clean
#
# CFLAGS are portable by default (no -march=native: tune for the target with its own
# -mcpu/-march and check the demo's results again). The warnings are errors.
CC ?= cc
AR ?= ar
CFLAGS ?= @CFLAGS@
WARN = -std=c99 -Wall -Wextra -Werror -pedantic
# the demo's heap check (GNU ld): make HEAP_CHECK= to build without it
HEAP_CHECK ?= -DTRACOPT_MPC_COUNT_HEAP -Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=free
LDLIBS = -lm

LIB_SRC = @LIB_SRC@
DEMO_SRC = demo.c tracopt_mpc_clock.c tracopt_mpc_plant.c
BUILD = build
LIB_OBJ = $(LIB_SRC:%.c=$(BUILD)/%.o)
PIC_OBJ = $(LIB_SRC:%.c=$(BUILD)/pic/%.o) $(BUILD)/pic/tracopt_mpc_clock.o
HEADERS = $(wildcard *.h)

all: libtracopt_mpc.a demo

$(BUILD)/%.o: %.c $(HEADERS)
	@mkdir -p $(BUILD)
	$(CC) $(WARN) $(CFLAGS) -c $< -o $@

$(BUILD)/pic/%.o: %.c $(HEADERS)
	@mkdir -p $(BUILD)/pic
	$(CC) $(WARN) $(CFLAGS) -fPIC -c $< -o $@

libtracopt_mpc.a: $(LIB_OBJ)
	$(AR) rcs $@ $^

libtracopt_mpc.so: $(PIC_OBJ)
	$(CC) $(CFLAGS) -shared -o $@ $^ $(LDLIBS)

shared: libtracopt_mpc.so

demo: demo.c tracopt_mpc_clock.c tracopt_mpc_plant.c libtracopt_mpc.a $(HEADERS)
	$(CC) $(WARN) $(CFLAGS) $(HEAP_CHECK) -o $@ demo.c tracopt_mpc_clock.c \
	    tracopt_mpc_plant.c libtracopt_mpc.a $(LDLIBS)

run: demo
	./demo

$(BUILD)/controller.o: $(LIB_OBJ)
	$(LD) -r -o $@ $^

symbols: $(BUILD)/controller.o
	nm -u $<

clean:
	rm -rf $(BUILD) libtracopt_mpc.a libtracopt_mpc.so demo

.PHONY: all shared run symbols clean
