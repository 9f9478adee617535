# Makefile of the generated controller tank_ogpc (mpcgen 0.1.0).
#   make          builds libtank_ogpc.a and the demo example/tank_ogpc_demo
#   make run      runs the demo (closed loop on the linear model)
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow -Wfloat-equal
CPPFLAGS += -Iinclude -Isrc
AR ?= ar

SRC = src/tank_ogpc.c src/tank_ogpc_data.c
OBJ = $(SRC:.c=.o)

all: libtank_ogpc.a example/tank_ogpc_demo

libtank_ogpc.a: $(OBJ)
	$(AR) rcs $@ $(OBJ)

example/tank_ogpc_demo: example/main.c libtank_ogpc.a
	$(CC) $(CPPFLAGS) $(CFLAGS) -o $@ example/main.c libtank_ogpc.a

run: example/tank_ogpc_demo
	./example/tank_ogpc_demo

clean:
	rm -f $(OBJ) libtank_ogpc.a example/tank_ogpc_demo

.PHONY: all run clean
