# Makefile of the pp_output_ism controller library (design "pp_output_ism").
#
#   make            libpp_output_ism.a, libpp_output_ism.so and the example pp_output_ism_example
#   make run        the example over example_input.csv
#   make clean
#
# Cross-compiling: make CC=arm-none-eabi-gcc (then use the static library).

CC ?= cc
AR ?= ar
# ISO C99, every warning an error; no FMA contraction, so the C rounds as the CasADi
# Function does (the equality tests compare to 1e-12).
WARNFLAGS = -std=c99 -pedantic -Wall -Wextra -Werror
OPTFLAGS ?= -O2 -ffp-contract=off
PICFLAGS = -fPIC
CFLAGS_ALL = $(WARNFLAGS) $(OPTFLAGS) $(PICFLAGS) $(CFLAGS)
# Relaxed for the CasADi-generated file only: its functions keep CasADi's uniform
# signature (arg, res, iw, w, mem) and leave iw, w and mem unused.
LAW_CFLAGS = -Wno-unused-parameter
LDLIBS = -lm

OBJS = pp_output_ism.o pp_output_ism_law.o

.PHONY: all run clean

all: libpp_output_ism.a libpp_output_ism.so pp_output_ism_example

pp_output_ism.o: pp_output_ism.c pp_output_ism.h pp_output_ism_law.h
	$(CC) $(CFLAGS_ALL) -c pp_output_ism.c -o $@

pp_output_ism_law.o: pp_output_ism_law.c
	$(CC) $(CFLAGS_ALL) $(LAW_CFLAGS) -c pp_output_ism_law.c -o $@

libpp_output_ism.a: $(OBJS)
	$(AR) rcs $@ $(OBJS)

libpp_output_ism.so: $(OBJS)
	$(CC) -shared $(OPTFLAGS) -o $@ $(OBJS) $(LDFLAGS) $(LDLIBS)

pp_output_ism_example: main.c pp_output_ism.h libpp_output_ism.a
	$(CC) $(WARNFLAGS) $(OPTFLAGS) $(CFLAGS) -o $@ main.c libpp_output_ism.a $(LDFLAGS) $(LDLIBS)

run: pp_output_ism_example
	./pp_output_ism_example example_input.csv

clean:
	rm -f $(OBJS) libpp_output_ism.a libpp_output_ism.so pp_output_ism_example
