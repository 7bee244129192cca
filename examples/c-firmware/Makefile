# The generated controller of the built-in rectangular mirror in a C program.
#   make            generate build/rectangular.{h,c} with mirror, compile, link
#   make run        and run it
# MIRROR is the mirror binary (default: the workspace's release build).
MIRROR ?= ../../target/release/mirror
CC ?= gcc
CFLAGS ?= -std=c99 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wdouble-promotion -O2

build/firmware: main.c build/rectangular.c build/rectangular.h
	$(CC) $(CFLAGS) -Ibuild main.c build/rectangular.c -lm -o $@

build/rectangular.c build/rectangular.h:
	mkdir -p build
	$(MIRROR) generate --lang c -o build/rectangular.c

run: build/firmware
	./build/firmware

clean:
	rm -rf build

.PHONY: run clean
