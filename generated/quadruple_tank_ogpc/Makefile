# Makefile of the generated controller quadruple_tank_ogpc (mpcgen 0.1.0).
#   make          builds libquadruple_tank_ogpc.a and the demo example/quadruple_tank_ogpc_demo
#   make run      runs the demo (closed loop on the linear model)
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow -Wfloat-equal
CPPFLAGS += -Iinclude -Isrc
AR ?= ar

SRC = src/quadruple_tank_ogpc.c src/quadruple_tank_ogpc_data.c src/mpcgen_qp.c
OBJ = $(SRC:.c=.o)

all: libquadruple_tank_ogpc.a example/quadruple_tank_ogpc_demo

libquadruple_tank_ogpc.a: $(OBJ)
	$(AR) rcs $@ $(OBJ)

example/quadruple_tank_ogpc_demo: example/main.c libquadruple_tank_ogpc.a
	$(CC) $(CPPFLAGS) $(CFLAGS) -o $@ example/main.c libquadruple_tank_ogpc.a -lm

run: example/quadruple_tank_ogpc_demo
	./example/quadruple_tank_ogpc_demo

clean:
	rm -f $(OBJ) libquadruple_tank_ogpc.a example/quadruple_tank_ogpc_demo

.PHONY: all run clean
