# Makefile of the generated controller cartpole_mpc (mpcgen 0.1.0).
#   make          builds libcartpole_mpc.a and the demo example/cartpole_mpc_demo
#   make run      runs the demo (closed loop on the linear model)
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -Wconversion -Wshadow -Wfloat-equal
CPPFLAGS += -Iinclude -Isrc
AR ?= ar

SRC = src/cartpole_mpc.c src/cartpole_mpc_data.c src/mpcgen_qp.c
OBJ = $(SRC:.c=.o)

all: libcartpole_mpc.a example/cartpole_mpc_demo

libcartpole_mpc.a: $(OBJ)
	$(AR) rcs $@ $(OBJ)

example/cartpole_mpc_demo: example/main.c libcartpole_mpc.a
	$(CC) $(CPPFLAGS) $(CFLAGS) -o $@ example/main.c libcartpole_mpc.a -lm

run: example/cartpole_mpc_demo
	./example/cartpole_mpc_demo

clean:
	rm -f $(OBJ) libcartpole_mpc.a example/cartpole_mpc_demo

.PHONY: all run clean
