# Makefile of the generated controller wood_berry_mpc (mpcgen 0.1.0).
#   make          builds libwood_berry_mpc.a and the demo example/wood_berry_mpc_demo
#   make run      runs the demo (closed loop on the linear model)
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow -Wfloat-equal
CPPFLAGS += -Iinclude -Isrc
AR ?= ar

SRC = src/wood_berry_mpc.c src/wood_berry_mpc_data.c src/mpcgen_qp.c
OBJ = $(SRC:.c=.o)

all: libwood_berry_mpc.a example/wood_berry_mpc_demo

libwood_berry_mpc.a: $(OBJ)
	$(AR) rcs $@ $(OBJ)

example/wood_berry_mpc_demo: example/main.c libwood_berry_mpc.a
	$(CC) $(CPPFLAGS) $(CFLAGS) -o $@ example/main.c libwood_berry_mpc.a -lm

run: example/wood_berry_mpc_demo
	./example/wood_berry_mpc_demo

clean:
	rm -f $(OBJ) libwood_berry_mpc.a example/wood_berry_mpc_demo

.PHONY: all run clean
