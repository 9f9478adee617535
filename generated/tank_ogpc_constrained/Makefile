# Makefile of the generated controller tank_ogpc_constrained (mpcgen 0.1.0).
#   make          builds libtank_ogpc_constrained.a and the demo example/tank_ogpc_constrained_demo
#   make run      runs the demo (closed loop on the linear model)
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow -Wfloat-equal
CPPFLAGS += -Iinclude -Isrc
AR ?= ar

SRC = src/tank_ogpc_constrained.c src/tank_ogpc_constrained_data.c src/mpcgen_qp.c
OBJ = $(SRC:.c=.o)

all: libtank_ogpc_constrained.a example/tank_ogpc_constrained_demo

libtank_ogpc_constrained.a: $(OBJ)
	$(AR) rcs $@ $(OBJ)

example/tank_ogpc_constrained_demo: example/main.c libtank_ogpc_constrained.a
	$(CC) $(CPPFLAGS) $(CFLAGS) -o $@ example/main.c libtank_ogpc_constrained.a -lm

run: example/tank_ogpc_constrained_demo
	./example/tank_ogpc_constrained_demo

clean:
	rm -f $(OBJ) libtank_ogpc_constrained.a example/tank_ogpc_constrained_demo

.PHONY: all run clean
