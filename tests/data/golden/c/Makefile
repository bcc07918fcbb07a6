# Makefile of the pp_output_ism controller library (design "pp_output_ism").
#
#   make            libpp_output_ism.a, libpp_output_ism.so and the example pp_output_ism_example (host)
#   make lib        the static library libpp_output_ism.a only: for any C compiler, e.g.
#                     make lib CC=arm-none-eabi-gcc CFLAGS="-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16"
#   make run        the example over example_input.csv
#   make clean
#
# Variables (on the command line or in the environment):
#   CC        the compiler (cc)
#   AR        the archiver; by default derived from CC when CC ends in gcc (arm-none-eabi-gcc ->
#             arm-none-eabi-ar, gcc -> ar), else ar. Pass AR=arm-none-eabi-gcc-ar for LTO.
#   CFLAGS    your flags (target, FPU, -g, ...), after the library's own
#   OPTFLAGS  optimisation (-O2 -ffp-contract=off); keep -ffp-contract=off
#   PICFLAGS  position-independent code for the shared library (-fPIC); PICFLAGS= for firmware
#             that does not want GOT-relative code in libpp_output_ism.a
# The library itself is ISO C99 with no operating-system call: only the example's real-time
# pacing (example_clock.c) is POSIX, and `make lib` does not build it.

CC ?= cc
# make's built-in AR is ar whatever CC is: derive the cross archiver unless AR was given
ifeq ($(origin AR),default)
ifneq ($(filter %gcc,$(lastword $(CC))),)
AR := $(patsubst %gcc,%ar,$(lastword $(CC)))
endif
endif
# ISO C99, every warning an error; no FMA contraction, so the C rounds as the CasADi
# Function does (the equality tests compare to 1e-12).
WARNFLAGS = -std=c99 -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Wmissing-prototypes -Wstrict-prototypes -Wshadow -Werror
OPTFLAGS ?= -O2 -ffp-contract=off
PICFLAGS ?= -fPIC
CFLAGS_ALL = $(WARNFLAGS) $(OPTFLAGS) $(PICFLAGS) $(CFLAGS)
LAW_CFLAGS = 
LDLIBS = -lm

OBJS = pp_output_ism.o pp_output_ism_law.o
EXAMPLE_SRCS = main.c example_clock.c

.PHONY: all lib run clean

all: libpp_output_ism.a libpp_output_ism.so pp_output_ism_example

lib: libpp_output_ism.a

pp_output_ism.o: pp_output_ism.c pp_output_ism.h pp_output_ism_law.h
	$(CC) $(CFLAGS_ALL) -c pp_output_ism.c -o $@

pp_output_ism_law.o: pp_output_ism_law.c
	$(CC) $(CFLAGS_ALL) $(LAW_CFLAGS) -c pp_output_ism_law.c -o $@

libpp_output_ism.a: $(OBJS)
	$(AR) rcs $@ $(OBJS)

libpp_output_ism.so: $(OBJS)
	$(CC) -shared $(OPTFLAGS) $(CFLAGS) -o $@ $(OBJS) $(LDFLAGS) $(LDLIBS)

pp_output_ism_example: $(EXAMPLE_SRCS) pp_output_ism.h example_clock.h libpp_output_ism.a
	$(CC) $(WARNFLAGS) $(OPTFLAGS) $(CFLAGS) -o $@ $(EXAMPLE_SRCS) libpp_output_ism.a $(LDFLAGS) $(LDLIBS)

run: pp_output_ism_example
	./pp_output_ism_example example_input.csv

clean:
	rm -f $(OBJS) libpp_output_ism.a libpp_output_ism.so pp_output_ism_example
