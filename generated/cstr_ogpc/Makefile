# Makefile of the generated controller cstr_ogpc (mpcgen 0.1.0).
#   make          builds libcstr_ogpc.a and the demo example/cstr_ogpc_demo
#   make run      runs the demo (closed loop on the linear model)
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow -Wfloat-equal
CPPFLAGS += -Iinclude -Isrc
AR ?= ar

SRC = src/cstr_ogpc.c src/cstr_ogpc_data.c src/mpcgen_qp.c
OBJ = $(SRC:.c=.o)

all: libcstr_ogpc.a example/cstr_ogpc_demo

libcstr_ogpc.a: $(OBJ)
	$(AR) rcs $@ $(OBJ)

example/cstr_ogpc_demo: example/main.c libcstr_ogpc.a
	$(CC) $(CPPFLAGS) $(CFLAGS) -o $@ example/main.c libcstr_ogpc.a -lm

run: example/cstr_ogpc_demo
	./example/cstr_ogpc_demo

clean:
	rm -f $(OBJ) libcstr_ogpc.a example/cstr_ogpc_demo

.PHONY: all run clean
